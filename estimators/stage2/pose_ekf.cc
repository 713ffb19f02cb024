#include "mrio/estimators/stage2/pose_ekf.h"

#include <cmath>

#include "mrio/core/so3.h"

namespace mrio {

void visitOptions(OptionsVisitor& v, Stage2Options& o) {
  v.choice("mode", o.mode, {"2d", "3d"});
  v.field("accel_noise", o.accel_noise);
  v.field("gyro_noise", o.gyro_noise);
  v.field("position_noise", o.position_noise);
  v.field("yaw_update_sigma", o.yaw_update_sigma);
  v.field("zero_velocity_sigma", o.zero_velocity_sigma);
  v.field("baro_offset_walk", o.baro_offset_walk);
  v.field("velocity_gate_chi2", o.velocity_gate_chi2);
  v.field("max_gated_in_row", o.max_gated_in_row);
}

std::string Stage2Options::validate() const {
  if (mode != "2d" && mode != "3d") return "stage2.mode must be 2d or 3d";
  if (!(accel_noise > 0.0 && gyro_noise > 0.0 && position_noise > 0.0 && yaw_update_sigma > 0.0 &&
        zero_velocity_sigma > 0.0))
    return "stage2: every noise and sigma must be > 0";
  if (!(baro_offset_walk >= 0.0)) return "stage2.baro_offset_walk must be >= 0";
  return "";
}

// ---- 2D: [x, y, v, yaw] ----

void PoseEkf2d::initialize(double x, double y, double v, double yaw, double sigma_v) {
  x_ << x, y, v, yaw;
  P_.setZero();
  P_(0, 0) = P_(1, 1) = 1e-8;
  P_(2, 2) = sigma_v * sigma_v;
  P_(3, 3) = 1e-8;
}

void PoseEkf2d::propagate(double accel_forward, double yaw_rate, double horizontal, double dt) {
  if (!(dt > 0.0)) return;
  const double v = x_(2), th = x_(3), c = std::cos(th), s = std::sin(th);
  Mat4 F = Mat4::Identity();
  F(0, 2) = horizontal * c * dt;
  F(0, 3) = -v * horizontal * s * dt;
  F(1, 2) = horizontal * s * dt;
  F(1, 3) = v * horizontal * c * dt;
  Mat4 Q = Mat4::Zero();
  Q(0, 0) = Q(1, 1) = options_.position_noise * options_.position_noise * dt;
  Q(2, 2) = options_.accel_noise * options_.accel_noise * dt;
  Q(3, 3) = options_.gyro_noise * options_.gyro_noise * dt;
  x_(0) += v * horizontal * c * dt;
  x_(1) += v * horizontal * s * dt;
  x_(2) += accel_forward * dt;
  x_(3) = wrapAngle(th + yaw_rate * dt);
  P_ = F * P_ * F.transpose() + Q;
}

void PoseEkf2d::update(const Eigen::Matrix<double, 1, 4>& H, double innovation, double variance) {
  const double S = (H * P_ * H.transpose())(0, 0) + variance;
  const Eigen::Vector4d K = P_ * H.transpose() / S;
  const Mat4 I_KH = Mat4::Identity() - K * H;
  P_ = I_KH * P_ * I_KH.transpose() + K * variance * K.transpose();
  x_ += K * innovation;
  x_(3) = wrapAngle(x_(3));
}

bool PoseEkf2d::updateSpeed(double z, double variance) {
  const double innovation = z - x_(2);
  const double S = P_(2, 2) + variance;
  // 1-dof gate at p = 0.001 when the 3-dof gate is enabled; a run of rejections that agree with
  // each other means the filter, not the radar, is off, so the next such measurement is taken.
  if (options_.velocity_gate_chi2 > 0.0 && innovation * innovation / S > 10.83 &&
      !speed_gate_.forceRejected(Eigen::Matrix<double, 1, 1>(z), Eigen::Matrix<double, 1, 1>(variance),
                                 options_.max_gated_in_row, 10.83))
    return false;
  speed_gate_.accepted();
  applySpeed(innovation, variance);
  return true;
}

void PoseEkf2d::applySpeed(double innovation, double variance) {
  update(Eigen::Matrix<double, 1, 4>(0.0, 0.0, 1.0, 0.0), innovation, variance);
}

void PoseEkf2d::updateZeroVelocity() {
  applySpeed(-x_(2), options_.zero_velocity_sigma * options_.zero_velocity_sigma);
}

void PoseEkf2d::updateYaw(double yaw, double variance) {
  const Eigen::Matrix<double, 1, 4> H(0.0, 0.0, 0.0, 1.0);
  update(H, wrapAngle(yaw - x_(3)), variance);
}

// ---- 3D: [p_w, v_b, b_h] ----

void PoseEkf3d::initialize(const Vec3& p_w, const Vec3& v_b, double sigma_v) {
  x_ << p_w, v_b, 0.0;
  P_.setZero();
  P_.block<3, 3>(0, 0).diagonal().setConstant(1e-8);
  P_.block<3, 3>(3, 3).diagonal().setConstant(sigma_v * sigma_v);
  P_(6, 6) = 1.0;  // unused until startBarometer
  baro_started_ = false;
}

void PoseEkf3d::startBarometer(double sigma) {
  x_(6) = 0.0;
  P_.row(6).setZero();
  P_.col(6).setZero();
  P_(6, 6) = sigma * sigma;
  baro_started_ = true;
}

void PoseEkf3d::propagate(const Vec3& accel_b, const Vec3& omega_b, const Mat3& R_wb, double dt) {
  if (!(dt > 0.0)) return;
  const Vec3 v = x_.segment<3>(3);
  Mat F = Mat::Identity();
  F.block<3, 3>(0, 3) = R_wb * dt;
  F.block<3, 3>(3, 3) = Mat3::Identity() - skew(omega_b) * dt;
  Mat Q = Mat::Zero();
  Q.block<3, 3>(0, 0).diagonal().setConstant(options_.position_noise * options_.position_noise * dt);
  Q.block<3, 3>(3, 3).diagonal().setConstant(options_.accel_noise * options_.accel_noise * dt);
  if (baro_started_) Q(6, 6) = options_.baro_offset_walk * options_.baro_offset_walk * dt;
  x_.head<3>() += R_wb * v * dt;
  x_.segment<3>(3) += (accel_b - omega_b.cross(v)) * dt;
  R_wb_ = R_wb;
  P_ = F * P_ * F.transpose() + Q;
}

template <int M>
void PoseEkf3d::update(const Eigen::Matrix<double, M, kDim>& H, const Eigen::Matrix<double, M, 1>& innovation,
                       const Eigen::Matrix<double, M, M>& R) {
  const Eigen::Matrix<double, M, M> S = H * P_ * H.transpose() + R;
  applyGain<M>(P_ * H.transpose() * S.inverse(), H, innovation, R);
}

template <int M>
void PoseEkf3d::applyGain(const Eigen::Matrix<double, kDim, M>& K, const Eigen::Matrix<double, M, kDim>& H,
                          const Eigen::Matrix<double, M, 1>& innovation,
                          const Eigen::Matrix<double, M, M>& R) {
  const Mat I_KH = Mat::Identity() - K * H;
  P_ = I_KH * P_ * I_KH.transpose() + K * R * K.transpose();  // Joseph form: consistent for any gain
  P_ = 0.5 * (P_ + P_.transpose());
  x_ += K * innovation;
}

bool PoseEkf3d::updateBodyVelocity(const Vec3& z_b, const Mat3& R, const Vec3& v_b_predicted_at_measurement) {
  const Vec3 innovation = z_b - v_b_predicted_at_measurement;
  const Mat3 S = P_.block<3, 3>(3, 3) + R;
  if (options_.velocity_gate_chi2 > 0.0 &&
      innovation.dot(S.ldlt().solve(innovation)) > options_.velocity_gate_chi2 &&
      !velocity_gate_.forceRejected(z_b, R, options_.max_gated_in_row, options_.velocity_gate_chi2))
    return false;
  velocity_gate_.accepted();
  applyVelocity(innovation, R);
  return true;
}

void PoseEkf3d::applyVelocity(const Vec3& innovation, const Mat3& R) {
  Eigen::Matrix<double, 3, kDim> H = Eigen::Matrix<double, 3, kDim>::Zero();
  H.block<3, 3>(0, 3).setIdentity();
  update<3>(H, innovation, R);
}

bool PoseEkf3d::updateHeight(double z, double variance, double gate_chi2) {
  Eigen::Matrix<double, 1, kDim> H = Eigen::Matrix<double, 1, kDim>::Zero();
  H(2) = 1.0;
  if (baro_started_) H(6) = 1.0;
  const double innovation = z - (H * x_)(0);
  const double S = (H * P_ * H.transpose())(0, 0) + variance;
  if (gate_chi2 > 0.0 && innovation * innovation / S > gate_chi2 &&
      !height_gate_.forceRejected(Eigen::Matrix<double, 1, 1>(z), Eigen::Matrix<double, 1, 1>(variance),
                                  options_.max_gated_in_row, gate_chi2))
    return false;
  height_gate_.accepted();
  // The height corrects the height, the vertical velocity and the offset only. The optimal gain
  // would also move the horizontal velocity through its correlation with the height on a slope, but
  // that correlation rests on Stage I's attitude, which this filter takes as exact: a tilt error
  // would turn every height correction into a speed error. Any gain keeps the Joseph form consistent.
  Vec K = P_ * H.transpose() / S;
  K(0) = K(1) = 0.0;
  const Vec3 up_b = R_wb_.transpose() * Vec3::UnitZ();
  K.segment<3>(3) = up_b * up_b.dot(K.segment<3>(3));
  applyGain<1>(K, H, Eigen::Matrix<double, 1, 1>(innovation), Eigen::Matrix<double, 1, 1>(variance));
  return true;
}

int PoseEkf3d::updateNonHolonomic(double lateral_sigma, double vertical_sigma, double gate_chi2) {
  int taken = 0;
  const double sigmas[2] = {lateral_sigma, vertical_sigma};
  for (int k = 0; k < 2; ++k) {
    const int i = 4 + k;  // v_b.y, v_b.z
    const double r = sigmas[k] * sigmas[k];
    if (!(r > 0.0)) continue;
    const double innovation = -x_(i);
    if (gate_chi2 > 0.0 && innovation * innovation / (P_(i, i) + r) > gate_chi2) continue;
    Eigen::Matrix<double, 1, kDim> H = Eigen::Matrix<double, 1, kDim>::Zero();
    H(i) = 1.0;
    update<1>(H, Eigen::Matrix<double, 1, 1>(innovation), Eigen::Matrix<double, 1, 1>(r));
    taken |= 1 << k;
  }
  return taken;
}

void PoseEkf3d::updateZeroVelocity() {
  // A standstill is never gated out.
  applyVelocity(-x_.segment<3>(3),
                Mat3::Identity() * options_.zero_velocity_sigma * options_.zero_velocity_sigma);
}

}  // namespace mrio
