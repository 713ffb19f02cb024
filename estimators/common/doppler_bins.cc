#include "mrio/estimators/common/doppler_bins.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mrio {

double detectDopplerBin(const std::vector<RadarPoint>& points, double known) {
  const auto multiplesOf = [&](double step, int* beyond_one) {
    for (const RadarPoint& p : points) {
      const double k = p.doppler / step;
      if (std::abs(k - std::round(k)) > 1e-3) return false;
      *beyond_one += std::abs(std::round(k)) >= 2.0 ? 1 : 0;
    }
    return true;
  };
  int beyond_one = 0;
  if (known > 0.0 && multiplesOf(known, &beyond_one)) return known;
  double step = std::numeric_limits<double>::infinity();
  for (const RadarPoint& p : points)
    if (std::abs(p.doppler) > 1e-6) step = std::min(step, std::abs(p.doppler));
  beyond_one = 0;
  // Values of only 0 and +-step could be any multiple of a finer bin.
  if (!std::isfinite(step) || step < 0.01 || !multiplesOf(step, &beyond_one) || beyond_one == 0) return 0.0;
  return step;
}

double binnedDopplerMean(double y, double bin, double mu, double s) {
  constexpr double kInvSqrt2 = 0.70710678118654752, kInvSqrt2Pi = 0.39894228040143268;
  const double a = (y - 0.5 * bin - mu) / s, b = (y + 0.5 * bin - mu) / s;
  const double mass = 0.5 * (std::erf(b * kInvSqrt2) - std::erf(a * kInvSqrt2));
  if (mass > 1e-12) return mu + s * kInvSqrt2Pi * (std::exp(-0.5 * a * a) - std::exp(-0.5 * b * b)) / mass;
  return a > 0.0 ? y - 0.5 * bin : y + 0.5 * bin;  // far outside the bin: its nearest edge
}

double zeroBinSelectionShift(double zero, double bin, double mu, double s) {
  constexpr double kInvSqrt2 = 0.70710678118654752, kInvSqrt2Pi = 0.39894228040143268;
  const double a = (zero - 0.5 * bin - mu) / s, b = (zero + 0.5 * bin - mu) / s;
  const double p_zero = 0.5 * (std::erf(b * kInvSqrt2) - std::erf(a * kInvSqrt2));
  // d/dmu of log(1 - P0), times s^2: s (phi(a) - phi(b)) / (1 - P0). Capped where the point should
  // hardly have been reported at all (P0 -> 1): there the Gaussian tail says little.
  const double kept = std::max(1.0 - p_zero, 0.05);
  return s * kInvSqrt2Pi * (std::exp(-0.5 * a * a) - std::exp(-0.5 * b * b)) / kept;
}

bool zeroBinRemoved(const std::string& mode, double bin, const std::vector<RadarPoint>& points,
                    char* zero_seen) {
  if (!(bin > 0.0)) return false;
  if (mode == "auto" && !*zero_seen)
    for (const RadarPoint& p : points) *zero_seen = *zero_seen || std::abs(p.doppler) < 0.5 * bin;
  return mode == "removed" || (mode == "auto" && !*zero_seen);
}

}  // namespace mrio
