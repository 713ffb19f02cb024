#include "mrio/estimators/common/barometer.h"

#include <algorithm>
#include <cmath>

namespace mrio {

namespace {
// Readings kept while no slot takes them (~80 s at 50 Hz): bounds memory on a radar-less stretch.
constexpr std::size_t kMaxPending = 4096;
}  // namespace

double pressureHeight(double pressure_pa, double reference_pa) {
  // Standard gravity, molar mass of dry air, the gas constant, the standard atmosphere's 15 C.
  constexpr double g_0 = 9.80665, M = 0.0289644, R = 8.3144598, T_0 = 288.15;
  return -R * T_0 / (g_0 * M) * std::log(pressure_pa / reference_pa);
}

void visitOptions(OptionsVisitor& v, BaroOptions& o) {
  v.field("enabled", o.enabled);
  v.field("reading_sigma", o.reading_sigma);
  v.field("slot_sigma_min", o.slot_sigma_min);
  v.field("reference_s", o.reference_s);
  v.field("gate_chi2", o.gate_chi2);
}

std::string BaroOptions::validate() const {
  if (!(reading_sigma > 0.0 && slot_sigma_min >= 0.0))
    return "baro: reading_sigma must be > 0, slot_sigma_min >= 0";
  if (!(reference_s > 0.0)) return "baro.reference_s must be > 0";
  return "";
}

bool BaroAltimeter::add(const PressureSample& p) {
  if (!(std::isfinite(p.pressure_pa) && p.pressure_pa > 0.0)) return false;
  pending_.push_back(p);
  if (!referenced_) {
    // Before the reference only the last reference_s count.
    const Timestamp keep = fromSeconds(options_.reference_s);
    while (pending_.front().t < p.t - keep) pending_.pop_front();
  }
  if (pending_.size() > kMaxPending) {
    pending_.pop_front();
    ++dropped_;
  }
  return true;
}

double BaroAltimeter::referenceSigma() const {
  return options_.reading_sigma / std::sqrt(static_cast<double>(std::max(1, reference_readings_)));
}

bool BaroAltimeter::setReference(Timestamp t, double z_body) {
  double sum = 0.0, sum_pa = 0.0;
  int n = 0;
  while (!pending_.empty() && pending_.front().t <= t) {
    if (pending_.front().t >= t - fromSeconds(options_.reference_s)) {
      sum += pressureHeight(pending_.front().pressure_pa);
      sum_pa += pending_.front().pressure_pa;
      ++n;
    }
    pending_.pop_front();
  }
  if (n == 0) return false;
  reference_pa_ = sum_pa / n;
  implausible_ = !(reference_pa_ >= kPlausibleMinPa && reference_pa_ <= kPlausibleMaxPa);
  reference_height_ = sum / n - z_body;
  referenced_ = true;
  reference_readings_ = n;
  return true;
}

std::optional<BaroHeight> BaroAltimeter::take(Timestamp t, double z_body) {
  if (pending_.empty() || pending_.front().t > t) return std::nullopt;
  if (!referenced_) {
    setReference(t, z_body);
    return std::nullopt;
  }
  if (implausible_) {
    while (!pending_.empty() && pending_.front().t <= t) pending_.pop_front();
    return std::nullopt;
  }
  double sum = 0.0;
  int n = 0;
  while (!pending_.empty() && pending_.front().t <= t) {
    sum += pressureHeight(pending_.front().pressure_pa);
    ++n;
    pending_.pop_front();
  }
  BaroHeight h;
  h.z = sum / n - reference_height_;
  h.sigma = std::max(options_.reading_sigma / std::sqrt(static_cast<double>(n)), options_.slot_sigma_min);
  h.readings = n;
  return h;
}

}  // namespace mrio
