#include "mrio/estimators/stage1/bias_aware_ekf.h"

#include <limits>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio {

void visitOptions(OptionsVisitor& v, Stage1Options& o) {
  v.field("accel_noise", o.accel_noise);
  v.field("gyro_noise", o.gyro_noise);
  v.field("accel_bias_walk", o.accel_bias_walk);
  v.field("gyro_bias_walk", o.gyro_bias_walk);
  v.field("init_accel_bias_sigma", o.init_accel_bias_sigma);
  v.field("init_gyro_bias_sigma", o.init_gyro_bias_sigma);
  v.field("init_tilt_sigma", o.init_tilt_sigma);
  v.field("init_yaw_sigma", o.init_yaw_sigma);
  v.field("init_velocity_sigma", o.init_velocity_sigma);
  v.field("zero_velocity_sigma", o.zero_velocity_sigma);
  v.field("zero_rate_sigma", o.zero_rate_sigma);
  v.field("velocity_gate_chi2", o.velocity_gate_chi2);
  v.field("max_gated_in_row", o.max_gated_in_row);
  v.field("standstill_gate_chi2", o.standstill_gate_chi2);
  v.field("zero_velocity_max_gated_in_row", o.zero_velocity_max_gated_in_row);
  v.field("zero_velocity_max_forced_speed", o.zero_velocity_max_forced_speed);
  v.field("zero_rate_max_gated_in_row", o.zero_rate_max_gated_in_row);
  v.choice("position_coupling", o.position_coupling, {"off", "zero_rate", "all"});
}

std::string Stage1Options::validate() const {
  const double positives[] = {accel_noise,           gyro_noise,           accel_bias_walk, gyro_bias_walk,
                              init_accel_bias_sigma, init_gyro_bias_sigma, init_tilt_sigma, init_yaw_sigma,
                              init_velocity_sigma,   zero_velocity_sigma,  zero_rate_sigma};
  for (double x : positives)
    if (!(x > 0.0)) return "stage1: every noise and sigma must be > 0";
  if (max_gated_in_row < 0 || zero_velocity_max_gated_in_row < 0 || zero_rate_max_gated_in_row < 0)
    return "stage1: max_gated_in_row counts must be >= 0";
  if (!(zero_velocity_max_forced_speed >= 0.0)) return "stage1.zero_velocity_max_forced_speed must be >= 0";
  if (position_coupling != "off" && position_coupling != "zero_rate" && position_coupling != "all")
    return "stage1.position_coupling must be off, zero_rate or all";
  return "";
}

BiasAwareEkf::BiasAwareEkf(const Stage1Options& options)
    : options_(options),
      couple_position_(options.position_coupling != "off"),
      couple_every_update_(options.position_coupling == "all") {}

void BiasAwareEkf::initialize(const Eigen::Quaterniond& q_wb, const Vec3& v_w, const Vec3& b_g,
                              double gyro_bias_sigma) {
  q_wb_ = q_wb.normalized();
  v_w_ = v_w;
  b_g_ = b_g;
  b_a_.setZero();
  P_.setZero();
  const double ts = options_.init_tilt_sigma, ys = options_.init_yaw_sigma;
  // Tilt uncertainty is about world x/y, yaw about world z; map into the body perturbation.
  const Mat3 R = q_wb_.toRotationMatrix();
  const Mat3 P_theta_w = Eigen::Vector3d(ts * ts, ts * ts, ys * ys).asDiagonal();
  P_.block<3, 3>(kTheta, kTheta) = R.transpose() * P_theta_w * R;
  P_.block<3, 3>(kVel, kVel) = Mat3::Identity() * options_.init_velocity_sigma * options_.init_velocity_sigma;
  P_.block<3, 3>(kBa, kBa) =
      Mat3::Identity() * options_.init_accel_bias_sigma * options_.init_accel_bias_sigma;
  P_.block<3, 3>(kBg, kBg) = Mat3::Identity() * gyro_bias_sigma * gyro_bias_sigma;
  C_p_.setZero();
  position_correction_.setZero();
  initialized_ = true;
}

BiasAwareEkf::Vec3 BiasAwareEkf::correctedAccel(const Vec3& accel_b) const {
  return accel_b - b_a_ + q_wb_.conjugate() * gravityWorld();
}

void BiasAwareEkf::propagate(const Vec3& accel_b, const Vec3& gyro_b, double dt) {
  if (!initialized_ || !(dt > 0.0)) return;
  const Vec3 a = accel_b - b_a_;
  const Vec3 w = gyro_b - b_g_;
  const Mat3 R = q_wb_.toRotationMatrix();

  // Error-state transition F = I + blocks (first order), applied block-wise: P <- F P F^T + Q.
  // F's non-trivial blocks: Ftt = Exp(-w dt), Ftg = -I dt, Fvt = -R [a]x dt, Fva = -R dt.
  const Mat3 Ftt = expSO3(-w * dt);
  const Mat3 Fvt = -R * skew(a) * dt;
  const Mat3 Fva = -R * dt;
  if (couple_position_) {
    // Stage II: p_dot = R_wb v_b, so an attitude error dtheta (right perturbation) moves it at
    // -R [v_b]x dtheta = -[v_w]x R dtheta. C_p <- (C_p + dt G P_theta,:) F^T, rows x and y of G.
    const Eigen::Matrix<double, 2, 3> G = (-skew(v_w_) * R).topRows<2>();
    Eigen::Matrix<double, 2, 12> A = C_p_ + dt * G * P_.middleRows<3>(kTheta);
    C_p_.middleCols<3>(kTheta) = A.middleCols<3>(kTheta) * Ftt.transpose() - dt * A.middleCols<3>(kBg);
    C_p_.middleCols<3>(kVel) = A.middleCols<3>(kVel) + A.middleCols<3>(kTheta) * Fvt.transpose() +
                               A.middleCols<3>(kBa) * Fva.transpose();
    C_p_.middleCols<3>(kBa) = A.middleCols<3>(kBa);
    C_p_.middleCols<3>(kBg) = A.middleCols<3>(kBg);
  }
  // FP = F * P (row blocks).
  Eigen::Matrix<double, 12, 12> FP;
  FP.middleRows<3>(kTheta) = Ftt * P_.middleRows<3>(kTheta) - dt * P_.middleRows<3>(kBg);
  FP.middleRows<3>(kVel) =
      P_.middleRows<3>(kVel) + Fvt * P_.middleRows<3>(kTheta) + Fva * P_.middleRows<3>(kBa);
  FP.middleRows<3>(kBa) = P_.middleRows<3>(kBa);
  FP.middleRows<3>(kBg) = P_.middleRows<3>(kBg);
  // P = FP * F^T (column blocks).
  P_.middleCols<3>(kTheta) = FP.middleCols<3>(kTheta) * Ftt.transpose() - dt * FP.middleCols<3>(kBg);
  P_.middleCols<3>(kVel) = FP.middleCols<3>(kVel) + FP.middleCols<3>(kTheta) * Fvt.transpose() +
                           FP.middleCols<3>(kBa) * Fva.transpose();
  P_.middleCols<3>(kBa) = FP.middleCols<3>(kBa);
  P_.middleCols<3>(kBg) = FP.middleCols<3>(kBg);
  P_.block<3, 3>(kTheta, kTheta).diagonal().array() += options_.gyro_noise * options_.gyro_noise * dt;
  P_.block<3, 3>(kVel, kVel).diagonal().array() += options_.accel_noise * options_.accel_noise * dt;
  P_.block<3, 3>(kBa, kBa).diagonal().array() += options_.accel_bias_walk * options_.accel_bias_walk * dt;
  P_.block<3, 3>(kBg, kBg).diagonal().array() += options_.gyro_bias_walk * options_.gyro_bias_walk * dt;

  // Nominal state (midpoint attitude for the velocity integration).
  const Eigen::Quaterniond q_mid = q_wb_ * expQuat(0.5 * w * dt);
  v_w_ += (q_mid * a + gravityWorld()) * dt;
  q_wb_ = (q_wb_ * expQuat(w * dt)).normalized();
}

Eigen::Vector2d BiasAwareEkf::takePositionCorrection() {
  const Eigen::Vector2d d = position_correction_;
  position_correction_.setZero();
  return d;
}

template <int M>
void BiasAwareEkf::update(const Eigen::Matrix<double, M, 1>& innovation,
                          const Eigen::Matrix<double, M, 12>& H, const Eigen::Matrix<double, M, M>& R,
                          bool standstill_rate) {
  const Eigen::Matrix<double, M, M> S = H * P_ * H.transpose() + R;
  const Eigen::Matrix<double, M, M> S_inv = S.inverse();
  const Eigen::Matrix<double, 12, M> K = P_ * H.transpose() * S_inv;
  if (couple_position_) {
    // The joint filter's gain on Stage II's position, and its cross-covariance after the update.
    const Eigen::Matrix<double, 2, M> K_p = C_p_ * H.transpose() * S_inv;
    if (standstill_rate || couple_every_update_) position_correction_ += K_p * innovation;
    C_p_ -= K_p * (H * P_);
  }
  const Eigen::Matrix<double, 12, 1> dx = K * innovation;
  const Mat12 I_KH = Mat12::Identity() - K * H;
  P_ = I_KH * P_ * I_KH.transpose() + K * R * K.transpose();  // Joseph form
  P_ = 0.5 * (P_ + P_.transpose());
  q_wb_ = (q_wb_ * expQuat(dx.template segment<3>(kTheta))).normalized();
  v_w_ += dx.template segment<3>(kVel);
  b_a_ += dx.template segment<3>(kBa);
  b_g_ += dx.template segment<3>(kBg);
}

Eigen::Matrix<double, 3, 12> BiasAwareEkf::bodyVelocityJacobian() const {
  const Mat3 R_wb = q_wb_.toRotationMatrix();
  Eigen::Matrix<double, 3, 12> H = Eigen::Matrix<double, 3, 12>::Zero();
  H.block<3, 3>(0, kTheta) = skew(R_wb.transpose() * v_w_);
  H.block<3, 3>(0, kVel) = R_wb.transpose();
  return H;
}

double BiasAwareEkf::velocityNis(const Vec3& z_b, const Mat3& R) const {
  const Eigen::Matrix<double, 3, 12> H = bodyVelocityJacobian();
  const Vec3 innovation = z_b - v_b();
  return innovation.dot((H * P_ * H.transpose() + R).ldlt().solve(innovation));
}

bool BiasAwareEkf::updateBodyVelocity(const Vec3& z_b, const Mat3& R,
                                      const Vec3& v_b_predicted_at_measurement, double* nis) {
  if (!initialized_) return false;
  const Eigen::Matrix<double, 3, 12> H = bodyVelocityJacobian();
  const Vec3 innovation = z_b - v_b_predicted_at_measurement;
  const Mat3 S = H * P_ * H.transpose() + R;
  const double chi2 = innovation.dot(S.ldlt().solve(innovation));
  if (nis) *nis = chi2;
  if (options_.velocity_gate_chi2 > 0.0 && chi2 > options_.velocity_gate_chi2 &&
      !velocity_gate_.forceRejected(z_b, R, options_.max_gated_in_row, options_.velocity_gate_chi2))
    return false;
  velocity_gate_.accepted();
  update<3>(innovation, H, R);
  return true;
}

double BiasAwareEkf::nis(const Vec3& innovation, const Eigen::Matrix<double, 3, 12>& H, const Mat3& R) const {
  return innovation.dot((H * P_ * H.transpose() + R).ldlt().solve(innovation));
}

// v = 0 is stated on the world velocity: the body-frame form R^T v_w = 0 would carry the attitude
// Jacobian [R^T v_w]x of the current (wrong, nonzero) velocity and turn a braking robot's
// velocity innovation into a spurious attitude (yaw on slopes) correction.
Eigen::Matrix<double, 3, 12> BiasAwareEkf::zeroVelocityJacobian() {
  Eigen::Matrix<double, 3, 12> H = Eigen::Matrix<double, 3, 12>::Zero();
  H.block<3, 3>(0, kVel).setIdentity();
  return H;
}

void BiasAwareEkf::updateZeroVelocity() { updateZeroVelocity(options_.zero_velocity_sigma); }

void BiasAwareEkf::updateZeroVelocity(double sigma) {
  if (!initialized_) return;
  update<3>(-v_w_, zeroVelocityJacobian(), Mat3::Identity() * sigma * sigma);
}

double BiasAwareEkf::zeroVelocityNis() const { return zeroVelocityNis(options_.zero_velocity_sigma); }

double BiasAwareEkf::zeroVelocityNis(double sigma) const {
  return nis(-v_w_, zeroVelocityJacobian(), Mat3::Identity() * sigma * sigma);
}

Eigen::Matrix<double, 3, 12> BiasAwareEkf::zeroRateJacobian() const {
  Eigen::Matrix<double, 3, 12> H = Eigen::Matrix<double, 3, 12>::Zero();
  H.block<3, 3>(0, kBg).setIdentity();
  return H;
}

double BiasAwareEkf::zeroRateSampleSigma(double sample_sigma) const {
  return sample_sigma > 0.0 ? sample_sigma : options_.zero_rate_sigma;
}

double BiasAwareEkf::zeroRateVariance(int n_samples, double sample_sigma) const {
  const double s = zeroRateSampleSigma(sample_sigma);
  return s * s / n_samples;
}

double BiasAwareEkf::zeroRateNis(const Vec3& mean_gyro_b, int n_samples, double sample_sigma) const {
  if (n_samples <= 0) return 0.0;
  const double s2 = zeroRateVariance(n_samples, sample_sigma);
  return nis(mean_gyro_b - b_g_, zeroRateJacobian(), Mat3::Identity() * s2);
}

bool BiasAwareEkf::passStandstillGate(double chi2, int* gated_in_row, int max_in_row) const {
  const double gate = options_.standstill_gate_chi2;
  if (gate > 0.0 && chi2 > gate && *gated_in_row < max_in_row) {
    ++*gated_in_row;
    return false;
  }
  *gated_in_row = 0;
  return true;
}

bool BiasAwareEkf::updateGatedZeroVelocity() {
  const int max_in_row = v_w_.norm() < options_.zero_velocity_max_forced_speed
                             ? options_.zero_velocity_max_gated_in_row
                             : std::numeric_limits<int>::max();
  if (!initialized_ || !passStandstillGate(zeroVelocityNis(), &zero_velocity_gated_in_row_, max_in_row))
    return false;
  updateZeroVelocity();
  return true;
}

bool BiasAwareEkf::updateGatedZeroRate(const Vec3& mean_gyro_b, int n_samples, double sample_sigma) {
  if (!initialized_ || n_samples <= 0 ||
      !passStandstillGate(zeroRateNis(mean_gyro_b, n_samples, sample_sigma), &zero_rate_gated_in_row_,
                          options_.zero_rate_max_gated_in_row))
    return false;
  updateZeroRate(mean_gyro_b, n_samples, sample_sigma);
  return true;
}

BiasAwareEkf::StandstillUpdate BiasAwareEkf::updateStandstill(const Vec3& mean_gyro_b, int n_samples) {
  StandstillUpdate r;
  r.velocity = updateGatedZeroVelocity();
  r.rate = updateGatedZeroRate(mean_gyro_b, n_samples);
  return r;
}

void BiasAwareEkf::updateTilt(const Eigen::Quaterniond& q_wb_ahrs, double sigma) {
  if (!initialized_) return;
  const Vec3 up_predicted = q_wb_.conjugate() * Vec3::UnitZ();
  const Vec3 up_measured = q_wb_ahrs.conjugate() * Vec3::UnitZ();
  Eigen::Matrix<double, 3, 12> H = Eigen::Matrix<double, 3, 12>::Zero();
  H.block<3, 3>(0, kTheta) = skew(up_predicted);
  update<3>(up_measured - up_predicted, H, Mat3::Identity() * sigma * sigma);
}

void BiasAwareEkf::updateZeroRate(const Vec3& mean_gyro_b, int n_samples, double sample_sigma) {
  if (!initialized_ || n_samples <= 0) return;
  const Eigen::Matrix<double, 3, 12> H = zeroRateJacobian();
  const double s2 = zeroRateVariance(n_samples, sample_sigma);
  update<3>(mean_gyro_b - b_g_, H, Mat3::Identity() * s2, true);
}

}  // namespace mrio
