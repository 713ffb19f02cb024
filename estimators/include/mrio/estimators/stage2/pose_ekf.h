#pragma once
// Stage II: the pose EKF at IMU rate, fed with Stage I's bias-corrected acceleration and
// updated asynchronously with radar ego-velocity and IMU yaw (Joseph form).
//  - PoseEkf2d: the paper's ground-robot state [x, y, v, yaw].
//  - PoseEkf3d: [p_w, v_b, b_h] with attitude from Stage I, for platforms that pitch and roll; b_h
//    is a barometer's offset (a random walk: pressure wanders with airflow and weather), used only
//    when the run has one.
#include <Eigen/Core>
#include <string>

#include "mrio/core/options_visitor.h"
#include "mrio/estimators/common/gate_recovery.h"

namespace mrio {

struct Stage2Options {
  std::string mode = "3d";            ///< "2d" (x, y, v, yaw) or "3d" (position, body velocity)
  double accel_noise = 0.05;          ///< [m/s^2/sqrt(Hz)] corrected acceleration, incl. offset error
  double gyro_noise = 0.002;          ///< [rad/s/sqrt(Hz)] yaw rate (2d)
  double position_noise = 1e-4;       ///< [m/sqrt(Hz)] keeps P well conditioned
  double yaw_update_sigma = 0.01;     ///< [rad] IMU yaw measurement (2d)
  double zero_velocity_sigma = 0.01;  ///< [m/s]
  /// [m/sqrt(s)] the barometer offset's random walk (3d): how fast its height reading may wander
  double baro_offset_walk = 0.005;
  double velocity_gate_chi2 = 16.27;  ///< chi-square gate (3 dof in 3d, 1 dof uses 10.83); <= 0 off
  int max_gated_in_row = 5;           ///< after this many rejections in a row the next one is taken
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, Stage2Options& o);

class PoseEkf2d {
 public:
  using Vec4 = Eigen::Vector4d;
  using Mat4 = Eigen::Matrix4d;
  explicit PoseEkf2d(const Stage2Options& options) : options_(options) {}
  void initialize(double x, double y, double v, double yaw, double sigma_v);
  /// `horizontal` is the horizontal share of the forward axis (cos of pitch) for slopes.
  void propagate(double accel_forward, double yaw_rate, double horizontal, double dt);
  bool updateSpeed(double z, double variance);
  void updateYaw(double yaw, double variance);
  void updateZeroVelocity();  ///< never gated
  /// Moves the position by a correction Stage I owes it (BiasAwareEkf::takePositionCorrection).
  void shiftPosition(const Eigen::Vector2d& dp_w) { x_.head<2>() += dp_w; }
  const Vec4& state() const { return x_; }
  const Mat4& covariance() const { return P_; }
  double speed() const { return x_(2); }
  double yaw() const { return x_(3); }

 private:
  void update(const Eigen::Matrix<double, 1, 4>& H, double innovation, double variance);
  void applySpeed(double innovation, double variance);
  Stage2Options options_;
  GateRecovery<1> speed_gate_;
  Vec4 x_ = Vec4::Zero();
  Mat4 P_ = Mat4::Identity();
};

class PoseEkf3d {
 public:
  using Vec3 = Eigen::Vector3d;
  using Mat3 = Eigen::Matrix3d;
  static constexpr int kDim = 7;  ///< [p_w (3), v_b (3), b_h]
  using Vec = Eigen::Matrix<double, kDim, 1>;
  using Mat = Eigen::Matrix<double, kDim, kDim>;
  explicit PoseEkf3d(const Stage2Options& options) : options_(options) {}
  void initialize(const Vec3& p_w, const Vec3& v_b, double sigma_v);
  /// accel_b: bias- and gravity-free body acceleration; omega_b: body rate; R_wb from Stage I.
  void propagate(const Vec3& accel_b, const Vec3& omega_b, const Mat3& R_wb, double dt);
  /// Radar ego-velocity; `v_b_predicted_at_measurement` as in Stage I (late slots).
  bool updateBodyVelocity(const Vec3& z_b, const Mat3& R, const Vec3& v_b_predicted_at_measurement);
  void updateZeroVelocity();
  /// Moves the horizontal position by a correction Stage I owes it (BiasAwareEkf::takePositionCorrection).
  void shiftPosition(const Eigen::Vector2d& dp_w) { x_.head<2>() += dp_w; }
  /// Ground-robot constraint (NonHolonomicOptions): v_b.y = 0 with lateral_sigma and v_b.z = 0 with
  /// vertical_sigma (an axis with sigma <= 0 is left out), each chi-square gated at gate_chi2 (1 dof,
  /// <= 0 off). Bit 0 of the result: lateral taken; bit 1: vertical taken.
  int updateNonHolonomic(double lateral_sigma, double vertical_sigma, double gate_chi2);
  /// Starts the barometer's offset: its reading is the height plus b_h, b_h ~ N(0, sigma^2) now (the
  /// reference was taken here). Until then b_h is not propagated.
  void startBarometer(double sigma);
  /// A barometric height z = p_w.z + b_h, chi-square gated at `gate_chi2` (1 dof; <= 0 off) with the
  /// velocity's recovery rule; false if gated. It corrects the height, the vertical velocity and b_h.
  bool updateHeight(double z, double variance, double gate_chi2);
  Vec3 p_w() const { return x_.head<3>(); }
  Vec3 v_b() const { return x_.segment<3>(3); }
  double baroOffset() const { return x_(6); }
  const Mat& covariance() const { return P_; }

 private:
  template <int M>
  void update(const Eigen::Matrix<double, M, kDim>& H, const Eigen::Matrix<double, M, 1>& innovation,
              const Eigen::Matrix<double, M, M>& R);
  /// The Joseph-form update with a given gain K (the optimal one from update, or a restricted one).
  template <int M>
  void applyGain(const Eigen::Matrix<double, kDim, M>& K, const Eigen::Matrix<double, M, kDim>& H,
                 const Eigen::Matrix<double, M, 1>& innovation, const Eigen::Matrix<double, M, M>& R);
  void applyVelocity(const Vec3& innovation, const Mat3& R);
  Stage2Options options_;
  GateRecovery<3> velocity_gate_;
  GateRecovery<1> height_gate_;
  bool baro_started_ = false;
  Mat3 R_wb_ = Mat3::Identity();  ///< Stage I's attitude at the last propagation
  Vec x_ = Vec::Zero();
  Mat P_ = Mat::Identity();
};

}  // namespace mrio
