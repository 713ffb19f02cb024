#pragma once
// Stage I: the bias-aware EKF. Fuses radar ego-velocity with IMU acceleration and estimates
// the accelerometer offset online, next to velocity (the paper's Eq. offset_kinematics with an
// explicit 3-axis offset). Gravity is removed with an attitude propagated from the gyro and
// corrected by the same velocity updates, so tilt errors and offset are told apart once the
// robot turns. Error state (right perturbation, conventions.h):
//   [dtheta (3, body), dv_w (3), db_a (3), db_g (3)]
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

#include "mrio/core/options_visitor.h"
#include "mrio/estimators/common/gate_recovery.h"

namespace mrio {

struct Stage1Options {
  // Continuous-time noise densities. Defaults suit MEMS IMUs of the Pixhawk / ADIS class;
  // the accelerometer offset walk is loose on purpose: it also absorbs temperature drift and
  // gravity-projection errors on slopes (the paper's point).
  double accel_noise = 0.02;  ///< [m/s^2/sqrt(Hz)]
  /// [rad/s/sqrt(Hz)] datasheets: 6e-5 (VN-100), 7e-5 (Pixhawk class) to 2e-4 (ADIS16448). Also the
  /// window's preintegration noise. 5e-4 (until session 18) let tilt take what was accelerometer bias:
  /// 2e-4 lowered mrio-ekf's mean 3D ATE on five of six groups of simulated runs (by 0.006-0.037 m; 2D
  /// within 0.003 m) and the window's accelerometer bias error on all six (by 6-38 %).
  double gyro_noise = 2e-4;
  /// [m/s^3/sqrt(Hz)] a cold MEMS IMU drifts by tenths of m/s^2 over minutes; 4e-3 lowered the 3D
  /// error over ten simulated six-radar runs by 12 % against 2e-3 with 2D unchanged (session-3 note)
  double accel_bias_walk = 4e-3;
  /// [rad/s^2/sqrt(Hz)] about the datasheet in-run stability of MEMS gyros. Between standstills
  /// the radars hardly see the bias, so a looser walk only lets driving move it (and the heading with
  /// it): 5e-6 took the mean 2D error of nine simulated slope runs from 0.37 to 0.32 m against 2e-5,
  /// loops unchanged (session-3 note).
  double gyro_bias_walk = 5e-6;
  double init_accel_bias_sigma = 0.1;  ///< [m/s^2]
  double init_gyro_bias_sigma = 0.01;  ///< [rad/s] after a static initialisation
  double init_tilt_sigma = 0.02;       ///< [rad]
  double init_yaw_sigma = 1e-4;        ///< [rad] odometry frame: yaw defined at start
  double init_velocity_sigma = 0.05;   ///< [m/s]
  double zero_velocity_sigma = 0.01;   ///< [m/s] standstill pseudo-measurement
  double zero_rate_sigma = 0.002;      ///< [rad/s] standstill gyro pseudo-measurement (per sample)
  double velocity_gate_chi2 = 16.27;   ///< chi-square 3 dof, p = 0.001; <= 0 disables
  int max_gated_in_row = 5;            ///< after this many rejections in a row the next one is taken
  /// Chi-square gate (3 dof, p = 0.001) on each standstill pseudo-measurement (zero velocity, zero
  /// rate); <= 0 disables. A robot still rolling below the radar's Doppler bin or still turning
  /// below the detector's rate threshold looks static; taken as such, the error goes into attitude
  /// and gyro bias through their correlations.
  double standstill_gate_chi2 = 16.27;
  int zero_velocity_max_gated_in_row = 5;  ///< ~0.5 s of slots: then the filter, not the robot, is off
  /// [m/s] ...but only while the filter is slower than this. Faster, a stop would have shown in the
  /// IMU as a deceleration the filter has integrated: the radars are blind (one radar facing a
  /// featureless stretch), not the robot still, and the filter coasts on the IMU until they see
  /// again. Forced at 0.5 m/s, a single side radar's 0.7 s blind spell stopped the filter for good.
  double zero_velocity_max_forced_speed = 0.2;
  int zero_rate_max_gated_in_row = 20;  ///< longer: a slow turn must never reach the bias
  /// Stage II integrates its position with this filter's attitude, so a heading this filter corrects
  /// (at a standstill, when the zero rate reveals the gyro bias the drive ran on) was wrong along the
  /// whole drive before it. The filter tracks the cross-covariance of Stage II's horizontal position
  /// error with its own state and hands over the position correction a joint filter would make:
  /// "all" from every update, "zero_rate" from the standstill gyro updates only, "off" none. The two
  /// agree to 0.01 m (mean 2D of each group of simulated runs) where a run starts with a standstill;
  /// on starts without one (the bias is learnt while driving, and the heading with it) "all" ended
  /// 0.78-1.20 m off against 1.59-2.26 m for "zero_rate" and 1.09-2.56 m for "off" (session 17).
  std::string position_coupling = "all";
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, Stage1Options& o);

class BiasAwareEkf {
 public:
  using Vec3 = Eigen::Vector3d;
  using Mat3 = Eigen::Matrix3d;
  using Mat12 = Eigen::Matrix<double, 12, 12>;
  static constexpr int kTheta = 0, kVel = 3, kBa = 6, kBg = 9;

  explicit BiasAwareEkf(const Stage1Options& options);

  /// Starts the filter at attitude q_wb, velocity v_w, gyro bias b_g (all in body frame).
  void initialize(const Eigen::Quaterniond& q_wb, const Vec3& v_w, const Vec3& b_g, double gyro_bias_sigma);
  bool initialized() const { return initialized_; }

  /// One IMU step of length dt with body-frame specific force and angular rate.
  void propagate(const Vec3& accel_b, const Vec3& gyro_b, double dt);
  /// Radar ego-velocity in the body frame. `v_b_predicted_at_measurement` is this filter's
  /// v_b at the measurement time (measurements are applied up to a slot late). Returns false
  /// when the innovation gate rejects it.
  bool updateBodyVelocity(const Vec3& z_b, const Mat3& R, const Vec3& v_b_predicted_at_measurement,
                          double* nis = nullptr);
  /// Standstill: v = 0 and the mean gyro over `n_samples` samples equals the gyro bias.
  /// Normalised innovation squared of a body-velocity measurement against the current state.
  double velocityNis(const Vec3& z_b, const Mat3& R) const;
  void updateZeroVelocity();
  /// v_w = 0 with a given per-axis sigma [m/s] (e.g. every radar point in the zero-Doppler bin).
  void updateZeroVelocity(double sigma);
  /// AHRS roll/pitch: the measured up direction in the body frame, R_wb_ahrs^T e_z. Its yaw is
  /// not used (it drifts without a magnetometer).
  void updateTilt(const Eigen::Quaterniond& q_wb_ahrs, double sigma);
  /// `sample_sigma` [rad/s]: the gyro's per-sample scatter at rest (<= 0: options().zero_rate_sigma).
  void updateZeroRate(const Vec3& mean_gyro_b, int n_samples, double sample_sigma = -1.0);
  /// Which standstill pseudo-measurements the gates let through.
  struct StandstillUpdate {
    bool velocity = false;
    bool rate = false;
  };
  /// Gated standstill: zero velocity, then (if n_samples > 0) zero rate, each against its NIS;
  /// a run of rejections longer than the options allow means the filter is off and is taken.
  StandstillUpdate updateStandstill(const Vec3& mean_gyro_b, int n_samples);
  /// The two halves of updateStandstill, each gated; true when taken.
  bool updateGatedZeroVelocity();
  bool updateGatedZeroRate(const Vec3& mean_gyro_b, int n_samples, double sample_sigma = -1.0);
  /// A slot without a standstill attempt: the gates' "in a row" counts start again, so gated
  /// attempts scattered over a drive never add up to a forced zero velocity.
  void endStandstillAttempts() {
    zero_velocity_gated_in_row_ = 0;
    zero_rate_gated_in_row_ = 0;
  }
  double zeroVelocityNis() const;
  double zeroVelocityNis(double sigma) const;
  double zeroRateNis(const Vec3& mean_gyro_b, int n_samples, double sample_sigma = -1.0) const;
  /// The per-sample sigma a zero-rate update applies: `sample_sigma`, or options().zero_rate_sigma
  /// when it is <= 0.
  double zeroRateSampleSigma(double sample_sigma) const;

  Eigen::Quaterniond q_wb() const { return q_wb_; }
  Vec3 v_w() const { return v_w_; }
  Vec3 v_b() const { return q_wb_.conjugate() * v_w_; }
  Vec3 accelBias() const { return b_a_; }
  Vec3 gyroBias() const { return b_g_; }
  Vec3 accelBiasVariance() const { return P_.block<3, 3>(kBa, kBa).diagonal(); }
  /// Bias- and gravity-free body acceleration for a measured specific force.
  Vec3 correctedAccel(const Vec3& accel_b) const;
  const Mat12& covariance() const { return P_; }
  const Stage1Options& options() const { return options_; }
  /// The horizontal position correction [m, world] owed to Stage II since the last call
  /// (options().position_coupling); zero when the coupling is off.
  Eigen::Vector2d takePositionCorrection();
  /// Cross-covariance of Stage II's horizontal position error with this filter's error state.
  const Eigen::Matrix<double, 2, 12>& positionCrossCovariance() const { return C_p_; }

 private:
  Eigen::Matrix<double, 3, 12> bodyVelocityJacobian() const;
  static Eigen::Matrix<double, 3, 12> zeroVelocityJacobian();
  Eigen::Matrix<double, 3, 12> zeroRateJacobian() const;
  bool passStandstillGate(double chi2, int* gated_in_row, int max_in_row) const;
  double zeroRateVariance(int n_samples, double sample_sigma) const;
  double nis(const Vec3& innovation, const Eigen::Matrix<double, 3, 12>& H, const Mat3& R) const;
  /// `standstill_rate`: a zero-rate update (the position correction is handed over for
  /// position_coupling "zero_rate").
  template <int M>
  void update(const Eigen::Matrix<double, M, 1>& innovation, const Eigen::Matrix<double, M, 12>& H,
              const Eigen::Matrix<double, M, M>& R, bool standstill_rate = false);

  Stage1Options options_;
  bool couple_position_ = false;      ///< position_coupling is not "off"
  bool couple_every_update_ = false;  ///< position_coupling "all"
  bool initialized_ = false;
  GateRecovery<3> velocity_gate_;
  int zero_velocity_gated_in_row_ = 0;
  int zero_rate_gated_in_row_ = 0;
  Eigen::Quaterniond q_wb_ = Eigen::Quaterniond::Identity();
  Vec3 v_w_ = Vec3::Zero();
  Vec3 b_a_ = Vec3::Zero();
  Vec3 b_g_ = Vec3::Zero();
  Mat12 P_ = Mat12::Identity();
  Eigen::Matrix<double, 2, 12> C_p_ = Eigen::Matrix<double, 2, 12>::Zero();
  Eigen::Vector2d position_correction_ = Eigen::Vector2d::Zero();
};

}  // namespace mrio
