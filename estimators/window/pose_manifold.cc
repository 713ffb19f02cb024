#include "mrio/estimators/window/pose_manifold.h"

#include <cmath>

#include "mrio/core/so3.h"

namespace mrio {

bool PoseManifold::Plus(const double* x, const double* delta, double* x_plus_delta) const {
  const Eigen::Map<const Eigen::Vector3d> dtheta(delta), dp(delta + 3);
  Eigen::Map<Eigen::Quaterniond> q_out(x_plus_delta);
  Eigen::Map<Eigen::Vector3d> p_out(x_plus_delta + 4);
  q_out = (poseQuat(x) * expQuat(dtheta)).normalized();
  p_out = posePos(x) + dp;
  return true;
}

bool PoseManifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  Eigen::Map<Eigen::Vector3d> dtheta(y_minus_x), dp(y_minus_x + 3);
  // Not the shortest rotation: the angle runs over [0, 2 pi) so that Plus(x, Minus(y, x)) gives y
  // back with its sign on the quaternion double cover (Ceres' manifold invariants).
  const Eigen::Quaterniond d = poseQuat(x).conjugate() * poseQuat(y);
  const double n = d.vec().norm();
  dtheta = n > 1e-12 ? Eigen::Vector3d(2.0 * std::atan2(n, d.w()) / n * d.vec())
                     : Eigen::Vector3d(2.0 / d.w() * d.vec());
  dp = posePos(y) - posePos(x);
  return true;
}

PoseManifold::PlusJacobianMatrix PoseManifold::plusJacobian(const double* x) {
  // d(q * (dtheta/2, 1))/d dtheta: the vector part gets (w I + [v]x)/2, the scalar part -v^T/2.
  const Eigen::Quaterniond q = poseQuat(x);
  const Eigen::Vector3d v = q.vec();
  PlusJacobianMatrix J = PlusJacobianMatrix::Zero();
  J.block<3, 3>(0, 0) = 0.5 * (q.w() * Eigen::Matrix3d::Identity() + skew(v));
  J.block<1, 3>(3, 0) = -0.5 * v.transpose();
  J.block<3, 3>(4, 3).setIdentity();
  return J;
}

PoseManifold::MinusJacobianMatrix PoseManifold::minusJacobian(const double* x) {
  // Log(q_x^-1 q_y) ~ 2 vec(q_x^-1 q_y) near y = x, and vec(q_x^-1 q_y) is linear in q_y.
  const Eigen::Quaterniond q = poseQuat(x);
  const Eigen::Vector3d v = q.vec();
  MinusJacobianMatrix J = MinusJacobianMatrix::Zero();
  J.block<3, 3>(0, 0) = 2.0 * (q.w() * Eigen::Matrix3d::Identity() - skew(v));
  J.block<3, 1>(0, 3) = -2.0 * v;
  J.block<3, 3>(3, 4).setIdentity();
  return J;
}

bool PoseManifold::PlusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<PlusJacobianMatrix>{jacobian} = plusJacobian(x);
  return true;
}

bool PoseManifold::MinusJacobian(const double* x, double* jacobian) const {
  Eigen::Map<MinusJacobianMatrix>{jacobian} = minusJacobian(x);
  return true;
}

}  // namespace mrio
