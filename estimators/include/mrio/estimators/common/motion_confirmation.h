#pragma once
// One radar solution is no proof of motion: at rest, behind static clutter removal, a scan may hold
// only multipath ghosts or a person walking past, and its solve reads metres per second with a
// small covariance. A solution counts as motion once the next one agrees with it, to within both
// covariances and what a bounded acceleration could change in between.
#include <Eigen/Core>
#include <optional>

#include "mrio/core/time.h"

namespace mrio {

class MotionConfirmation {
 public:
  /// `max_gap_s`: the next solution must follow within this; `max_accel`: [m/s^2] the velocity change
  /// allowed per second between the two; `gate_chi2`: the agreement test (3 dof).
  explicit MotionConfirmation(double max_gap_s = 0.3, double max_accel = 1.0, double gate_chi2 = 16.27)
      : max_gap_s_(max_gap_s), max_accel_(max_accel), gate_chi2_(gate_chi2) {}
  /// A solution that says "moving": true when it agrees with the previous one. Either way it is the
  /// one the next is judged against, so a drive confirms every solution after its first.
  bool confirm(Timestamp t, const Eigen::Vector3d& v, const Eigen::Matrix3d& cov);
  /// A solution that says anything else: the candidate is dropped.
  void reset() { candidate_.reset(); }

 private:
  struct Candidate {
    Timestamp t;
    Eigen::Vector3d v;
    Eigen::Matrix3d cov;
  };
  double max_gap_s_, max_accel_, gate_chi2_;
  std::optional<Candidate> candidate_;
};

}  // namespace mrio
