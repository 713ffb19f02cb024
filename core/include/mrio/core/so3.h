#pragma once
// SO(3) helpers following conventions.h (right perturbation, Hamilton quaternions).
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mrio {

inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

/// Exp map: rotation vector -> unit quaternion.
Eigen::Quaterniond expQuat(const Eigen::Vector3d& phi);
inline Eigen::Matrix3d expSO3(const Eigen::Vector3d& phi) { return expQuat(phi).toRotationMatrix(); }
/// Log map: unit quaternion -> rotation vector, angle in [0, pi].
Eigen::Vector3d logQuat(const Eigen::Quaterniond& q);
inline Eigen::Vector3d logSO3(const Eigen::Matrix3d& R) { return logQuat(Eigen::Quaterniond(R)); }
/// Right Jacobian of SO(3) and its inverse.
Eigen::Matrix3d rightJacobianSO3(const Eigen::Vector3d& phi);
Eigen::Matrix3d rightJacobianInvSO3(const Eigen::Vector3d& phi);

/// Yaw (rotation about world z, ZYX Euler) of R_wb, in radians (-pi, pi].
double yawOf(const Eigen::Matrix3d& R_wb);
inline double yawOf(const Eigen::Quaterniond& q_wb) { return yawOf(q_wb.toRotationMatrix()); }
/// d yawOf(R_wb Exp(dtheta)) / d dtheta at 0 (the right perturbation of conventions.h).
Eigen::RowVector3d yawJacobian(const Eigen::Matrix3d& R_wb);
/// Roll and pitch (ZYX Euler) of R_wb.
double rollOf(const Eigen::Matrix3d& R_wb);
double pitchOf(const Eigen::Matrix3d& R_wb);
/// R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Matrix3d rotationFromRpy(double roll, double pitch, double yaw);
/// Wrap an angle to (-pi, pi].
double wrapAngle(double a);

/// Roll/pitch attitude that makes the measured specific force point up (yaw = 0).
Eigen::Quaterniond attitudeFromGravity(const Eigen::Vector3d& accel_b);

}  // namespace mrio
