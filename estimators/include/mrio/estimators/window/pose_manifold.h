#pragma once
// The pose parameter block of the window: ambient [qx qy qz qw px py pz] (Eigen's quaternion
// coefficient order, q_wb then p_wb), tangent [dtheta (body, right perturbation), dp (world)]:
//   Plus(x, d)  = (q * Exp(dtheta), p + dp)
//   Minus(y, x) = (Log(q_x^-1 * q_y), p_y - p_x)
// Cost functions compute their Jacobians in the tangent space and lift them to the ambient space
// with MinusJacobian, so that ambient Jacobian * PlusJacobian is exactly the tangent Jacobian.
#include <ceres/manifold.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mrio {

class PoseManifold : public ceres::Manifold {
 public:
  static constexpr int kAmbient = 7, kTangent = 6;
  using PlusJacobianMatrix = Eigen::Matrix<double, kAmbient, kTangent, Eigen::RowMajor>;
  using MinusJacobianMatrix = Eigen::Matrix<double, kTangent, kAmbient, Eigen::RowMajor>;

  int AmbientSize() const override { return kAmbient; }
  int TangentSize() const override { return kTangent; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;

  static PlusJacobianMatrix plusJacobian(const double* x);
  static MinusJacobianMatrix minusJacobian(const double* x);
};

/// Read-only views of a pose block.
inline Eigen::Map<const Eigen::Quaterniond> poseQuat(const double* x) {
  return Eigen::Map<const Eigen::Quaterniond>(x);
}
inline Eigen::Map<const Eigen::Vector3d> posePos(const double* x) {
  return Eigen::Map<const Eigen::Vector3d>(x + 4);
}

}  // namespace mrio
