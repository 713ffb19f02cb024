#include "mrio/estimators/common/motion_confirmation.h"

#include <Eigen/Cholesky>

namespace mrio {

bool MotionConfirmation::confirm(Timestamp t, const Eigen::Vector3d& v, const Eigen::Matrix3d& cov) {
  bool agrees = false;
  if (candidate_) {
    const double dt = toSeconds(t - candidate_->t);
    const Eigen::Vector3d d = v - candidate_->v;
    const double change = max_accel_ * dt;
    const Eigen::Matrix3d S = cov + candidate_->cov + Eigen::Matrix3d::Identity() * change * change;
    agrees = dt > 0.0 && dt <= max_gap_s_ && d.dot(S.ldlt().solve(d)) <= gate_chi2_;
  }
  candidate_ = Candidate{t, v, cov};  // the next solution is judged against this one
  return agrees;
}

}  // namespace mrio
