#include "mrio/estimators/common/nonholonomic.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace mrio {

void visitOptions(OptionsVisitor& v, NonHolonomicOptions& o) {
  v.choice("mode", o.mode, {"auto", "on", "off"});
  v.field("lateral_sigma", o.lateral_sigma);
  v.field("vertical_sigma", o.vertical_sigma);
  v.field("turn_lever", o.turn_lever);
  v.field("gate_chi2", o.gate_chi2);
  v.field("check_nis", o.check_nis);
  v.field("check_slots", o.check_slots);
  v.field("check_min_slots", o.check_min_slots);
}

std::string NonHolonomicOptions::validate() const {
  if (mode != "auto" && mode != "on" && mode != "off") return "nonholonomic.mode must be auto, on or off";
  if (!(lateral_sigma >= 0.0 && vertical_sigma >= 0.0))
    return "nonholonomic.lateral_sigma and vertical_sigma must be >= 0 (0: that axis off)";
  if (!(turn_lever >= 0.0)) return "nonholonomic.turn_lever must be >= 0";
  if (!(check_nis > 0.0)) return "nonholonomic.check_nis must be > 0";
  if (check_slots < 1 || check_min_slots < 1)
    return "nonholonomic.check_slots and check_min_slots must be >= 1";
  return "";
}

double NonHolonomicCheck::axisSigma(int axis, double yaw_rate) const {
  if (axis == 2) return options_.vertical_sigma;
  if (!(options_.lateral_sigma > 0.0)) return 0.0;
  const double lever = yaw_rate * options_.turn_lever;
  return std::sqrt(options_.lateral_sigma * options_.lateral_sigma + lever * lever);
}

void NonHolonomicCheck::addRadar(const Eigen::Vector3d& v_b, const Eigen::Matrix3d& cov, double yaw_rate) {
  if (!v_b.allFinite() || !cov.allFinite()) return;
  ++slots_;
  const double step = 1.0 / std::min(slots_, options_.check_slots);
  for (int axis = 1; axis <= 2; ++axis) {
    const double s = axisSigma(axis, yaw_rate);
    const double nis = v_b(axis) * v_b(axis) / std::max(cov(axis, axis) + s * s, 1e-12);
    double& mean = mean_nis_[axis - 1];
    mean += step * (nis - mean);
    if (slots_ >= options_.check_min_slots) max_mean_nis_[axis - 1] = std::max(max_mean_nis_[axis - 1], mean);
  }
}

bool NonHolonomicCheck::active(int axis) const {
  if (options_.mode == "off") return false;
  if (options_.mode == "on") return true;
  return slots_ >= options_.check_min_slots && mean_nis_[axis - 1] < options_.check_nis;
}

double NonHolonomicCheck::sigma(int axis, double yaw_rate) const {
  return active(axis) ? axisSigma(axis, yaw_rate) : 0.0;
}

std::string NonHolonomicCheck::note(long long lateral_taken, long long vertical_taken,
                                    long long gated) const {
  char buf[640];
  if (options_.mode == "off") return "ground-robot constraint (nonholonomic.mode off): not applied";
  const bool failed = options_.mode == "auto" &&
                      (max_mean_nis_[0] >= options_.check_nis || max_mean_nis_[1] >= options_.check_nis);
  std::snprintf(buf, sizeof buf,
                "ground-robot constraint (nonholonomic.mode %s, v_b.y and v_b.z = 0 with %.3g / %.3g m/s): "
                "lateral at %lld slots, vertical at %lld, %lld gated; the radar's own sideways / vertical "
                "body velocity over %d moving slots: mean NIS %.2f / %.2f (highest %.2f / %.2f; a ground "
                "robot's is ~1 or less, check_nis %.3g)%s",
                options_.mode.c_str(), options_.lateral_sigma, options_.vertical_sigma, lateral_taken,
                vertical_taken, gated, slots_, mean_nis_[0], mean_nis_[1], max_mean_nis_[0], max_mean_nis_[1],
                options_.check_nis,
                failed ? ". Where the NIS was above check_nis the body moved sideways or vertically as a "
                         "ground robot does not (a handheld or legged platform, or a body x that is not "
                         "forward), and that axis was off"
                       : "");
  return buf;
}

}  // namespace mrio
