#pragma once
// IMU and AHRS error models: white noise, turn-on bias, Gauss-Markov bias instability, bias random
// walk and a temperature-driven drift (a cold unit settling exponentially plus a slow oscillation of
// the enclosure temperature), and an AHRS attitude with correlated tilt error and drifting yaw.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

#include "mrio/core/options_visitor.h"
#include "mrio/core/rig.h"
#include "mrio/core/types.h"
#include "mrio/sim/motion.h"
#include "mrio/sim/rng.h"

namespace mrio::sim {

/// One sensor triad (gyro in rad/s, accel in m/s^2).
struct ImuTriadModel {
  double noise_density = 0.0;       ///< white noise [unit/sqrt(Hz)]
  double bias_turn_on = 0.0;        ///< [unit] 1-sigma constant bias per axis, drawn at power-on
  double bias_instability = 0.0;    ///< [unit] steady-state sigma of a first-order Gauss-Markov bias
  double bias_time_constant = 300;  ///< [s] of that Gauss-Markov process
  double bias_random_walk = 0.0;    ///< [unit/sqrt(s)]
  /// Temperature-driven drift per axis: A (1 - exp(-t/tau)) + B (sin(2 pi t/P + phi) - sin(phi)), with
  /// random signs and phases; [unit].
  Eigen::Vector3d thermal_amplitude = Eigen::Vector3d::Zero();
  Eigen::Vector3d thermal_sine_amplitude = Eigen::Vector3d::Zero();
};

struct ThermalModel {
  double time_constant = 150.0;   ///< [s] settling of the unit to the tunnel temperature
  double sine_period = 300.0;     ///< [s] slow temperature oscillation
  double amplitude_spread = 0.3;  ///< relative random spread of the amplitudes
};

struct AhrsModel {
  bool enabled = true;                 ///< publish orientation
  double tilt_sigma_deg = 0.5;         ///< roll/pitch error (Gauss-Markov)
  double tilt_time_constant = 20.0;    ///< [s]
  double accel_coupling = 0.2;         ///< fraction of (low-passed) horizontal acceleration / g seen as tilt
  double yaw_drift_deg_per_min = 1.0;  ///< 1-sigma of a constant yaw drift rate
  double yaw_random_walk_deg_per_sqrt_s = 0.02;
  bool random_yaw_offset = true;  ///< the AHRS heading reference is unrelated to the odometry frame
};

struct ImuProfile {
  std::string name = "ideal";
  std::string description;
  double rate_hz = 200.0;
  ImuTriadModel gyro, accel;
  ThermalModel thermal;
  AhrsModel ahrs;
  /// Empty when consistent, else what is wrong.
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, ImuProfile& p);

/// Strict YAML (unknown keys are errors naming the file and key). Throws ConfigError.
ImuProfile loadImuProfile(const std::string& path);
ImuProfile loadImuProfileFromString(const std::string& yaml, const std::string& name);

struct BiasSample {
  double t = 0.0;                                   ///< [s] since the start of the run
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  ///< IMU frame [m/s^2]
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   ///< IMU frame [rad/s]
};

class ImuSimulator {
 public:
  /// `noise_free`: exact specific force and rate, no bias, exact AHRS (physics self-tests).
  ImuSimulator(const ImuProfile& profile, const Pose3& T_bi, bool noise_free, Rng rng);
  /// Call in time order, once per IMU period. `st` is the body state at `stamp`.
  ImuSample sample(const BodyState& st, Timestamp stamp);
  /// Bias (turn-on + instability + random walk + thermal) at the last sample.
  const BiasSample& bias() const { return bias_; }
  /// Yaw of the AHRS reference frame relative to the odometry frame at t = 0 [rad].
  double ahrsYawOffset() const { return yaw_offset_; }

  /// Specific force and angular rate (IMU frame) without any error.
  static void ideal(const BodyState& st, const Pose3& T_bi, Eigen::Vector3d* accel_i,
                    Eigen::Vector3d* gyro_i);

 private:
  Eigen::Vector3d thermal(const Eigen::Vector3d& amp, const Eigen::Vector3d& sine,
                          const Eigen::Vector3d& phase, double t) const;
  ImuProfile p_;
  Pose3 T_bi_;
  bool noise_free_;
  Rng rng_;
  double last_t_ = -1.0;
  Eigen::Vector3d ba0_, bg0_, ba_gm_, bg_gm_, ba_rw_, bg_rw_;
  Eigen::Vector3d a_amp_, a_sine_, a_phase_, g_amp_, g_sine_, g_phase_;
  double yaw_offset_ = 0.0, yaw_rate_ = 0.0, yaw_rw_ = 0.0;
  Eigen::Vector2d tilt_gm_ = Eigen::Vector2d::Zero();
  Eigen::Vector3d accel_lp_ = Eigen::Vector3d::Zero();
  BiasSample bias_;
};

}  // namespace mrio::sim
