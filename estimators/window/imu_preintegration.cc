#include "mrio/estimators/window/imu_preintegration.h"

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio {

void ImuPreintegration::integrate(double dt, const Vec3& accel_b, const Vec3& gyro_b) {
  if (!(dt > 0.0)) return;
  samples_.push_back({dt, accel_b, gyro_b});
  step(samples_.back());
}

void ImuPreintegration::reintegrate(const Vec3& accel_bias, const Vec3& gyro_bias) {
  b_a_ = accel_bias;
  b_g_ = gyro_bias;
  reset();
  for (const Sample& s : samples_) step(s);
}

void ImuPreintegration::reset() {
  dt_ = 0.0;
  dR_.setIdentity();
  dv_.setZero();
  dp_.setZero();
  cov_.setZero();
  dR_dbg_.setZero();
  dv_dba_.setZero();
  dv_dbg_.setZero();
  dp_dba_.setZero();
  dp_dbg_.setZero();
}

void ImuPreintegration::step(const Sample& s) {
  const double dt = s.dt, dt2 = dt * dt;
  const Vec3 a = s.accel_b - b_a_;
  const Vec3 w = s.gyro_b - b_g_;
  const Mat3 dR_step = expSO3(w * dt);
  const Mat3 Jr = rightJacobianSO3(w * dt);
  const Mat3 dR_a_skew = dR_ * skew(a);

  // Error propagation, tangent [dtheta, dv, dp] (Forster et al., eq. 62-63).
  Mat9 A = Mat9::Identity();
  A.block<3, 3>(0, 0) = dR_step.transpose();
  A.block<3, 3>(3, 0) = -dR_a_skew * dt;
  A.block<3, 3>(6, 0) = -0.5 * dR_a_skew * dt2;
  A.block<3, 3>(6, 3) = Mat3::Identity() * dt;
  Eigen::Matrix<double, 9, 6> B = Eigen::Matrix<double, 9, 6>::Zero();
  B.block<3, 3>(0, 3) = Jr * dt;
  B.block<3, 3>(3, 0) = dR_ * dt;
  B.block<3, 3>(6, 0) = 0.5 * dR_ * dt2;
  // Discrete noise of a continuous density over one step.
  Eigen::Matrix<double, 6, 6> Q = Eigen::Matrix<double, 6, 6>::Zero();
  Q.diagonal().head<3>().setConstant(noise_.accel_noise * noise_.accel_noise / dt);
  Q.diagonal().tail<3>().setConstant(noise_.gyro_noise * noise_.gyro_noise / dt);
  cov_ = A * cov_ * A.transpose() + B * Q * B.transpose();

  // Bias Jacobians (Forster et al., appendix B), position and velocity before rotation.
  dp_dba_ += dv_dba_ * dt - 0.5 * dR_ * dt2;
  dp_dbg_ += dv_dbg_ * dt - 0.5 * dR_a_skew * dR_dbg_ * dt2;
  dv_dba_ -= dR_ * dt;
  dv_dbg_ -= dR_a_skew * dR_dbg_ * dt;
  dR_dbg_ = dR_step.transpose() * dR_dbg_ - Jr * dt;

  // The specific force is rotated at the step's midpoint: second-order accurate under rotation
  // (the error terms above keep the start rotation; the difference is of order |w| dt).
  const Vec3 a_w_step = dR_ * expSO3(0.5 * w * dt) * a;
  dp_ += dv_ * dt + 0.5 * a_w_step * dt2;
  dv_ += a_w_step * dt;
  dR_ = dR_ * dR_step;
  dt_ += dt;
}

ImuPreintegration::Mat3 ImuPreintegration::correctedDR(const Vec3& gyro_bias) const {
  return dR_ * expSO3(dR_dbg_ * (gyro_bias - b_g_));
}

ImuPreintegration::Vec3 ImuPreintegration::correctedDv(const Vec3& accel_bias, const Vec3& gyro_bias) const {
  return dv_ + dv_dba_ * (accel_bias - b_a_) + dv_dbg_ * (gyro_bias - b_g_);
}

ImuPreintegration::Vec3 ImuPreintegration::correctedDp(const Vec3& accel_bias, const Vec3& gyro_bias) const {
  return dp_ + dp_dba_ * (accel_bias - b_a_) + dp_dbg_ * (gyro_bias - b_g_);
}

void ImuPreintegration::predict(const Mat3& R_wb_i, const Vec3& p_w_i, const Vec3& v_w_i,
                                const Vec3& accel_bias, const Vec3& gyro_bias, Mat3* R_wb_j, Vec3* p_w_j,
                                Vec3* v_w_j) const {
  const Vec3 g = gravityWorld();
  *R_wb_j = R_wb_i * correctedDR(gyro_bias);
  *v_w_j = v_w_i + g * dt_ + R_wb_i * correctedDv(accel_bias, gyro_bias);
  *p_w_j = p_w_i + v_w_i * dt_ + 0.5 * g * dt_ * dt_ + R_wb_i * correctedDp(accel_bias, gyro_bias);
}

}  // namespace mrio
