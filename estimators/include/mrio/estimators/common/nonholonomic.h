#pragma once
// The ground-robot motion constraint: a wheeled or tracked body does not slide sideways or move
// vertically, so v_b.y = 0 and v_b.z = 0 are pseudo-measurements (a few cm/s of skid in turns and of
// floor bumps are what their sigmas allow). The radars measure v_b.y and v_b.z only as noisily as
// v_b.x; the constraint takes that noise out of the path, and with it a share of the error over 10 m.
// Whether the platform is a ground robot is checked, not assumed: the radar's own sideways and
// vertical body velocity must fit the constraint (a handheld rig, a legged robot or a body frame
// whose x is not forward fails the check and the constraint stays off, with a note).
#include <Eigen/Core>
#include <string>

#include "mrio/core/options_visitor.h"

namespace mrio {

struct NonHolonomicOptions {
  /// auto: applied per axis while the check passes; on: always (3d Stage II); off: never.
  std::string mode = "auto";
  double lateral_sigma = 0.03;   ///< [m/s] sideways skid of the body origin
  double vertical_sigma = 0.03;  ///< [m/s] floor bumps
  /// [m] how far the body origin may sit from the turning centre: the lateral sigma grows by
  /// |yaw rate| x this in turns (REP-105 puts base_link at the centre; a skid-steer's moves).
  double turn_lever = 0.1;
  double gate_chi2 = 10.83;  ///< per axis, 1 dof, p = 0.001; <= 0 off
  /// The check: running mean (over ~check_slots moving slots) of v^2 / (sigma_radar^2 + sigma^2) of
  /// the radar's own solves per axis; a ground robot's stays near or below 1. Above check_nis the
  /// axis is off. Judged after check_min_slots moving slots (off until then).
  double check_nis = 4.0;
  int check_slots = 100;
  int check_min_slots = 20;
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, NonHolonomicOptions& o);

class NonHolonomicCheck {
 public:
  explicit NonHolonomicCheck(const NonHolonomicOptions& options) : options_(options) {}
  /// A moving slot's radar ego-velocity (body frame) with its covariance, and the body yaw rate.
  void addRadar(const Eigen::Vector3d& v_b, const Eigen::Matrix3d& cov, double yaw_rate);
  /// The sigma to apply now on the lateral (axis 1) or vertical (axis 2) body velocity; 0: not now.
  double sigma(int axis, double yaw_rate) const;
  bool active(int axis) const;
  double meanNis(int axis) const { return mean_nis_[axis - 1]; }
  /// The run-summary line: what was applied, or why not.
  std::string note(long long lateral_taken, long long vertical_taken, long long gated) const;

 private:
  double axisSigma(int axis, double yaw_rate) const;
  NonHolonomicOptions options_;
  int slots_ = 0;
  double mean_nis_[2] = {0.0, 0.0};
  double max_mean_nis_[2] = {0.0, 0.0};  ///< the highest the running means reached once judged
};

}  // namespace mrio
