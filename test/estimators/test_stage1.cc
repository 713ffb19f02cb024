// Stage I, the bias-aware EKF: convergence to a constant and a ramping 3-axis accelerometer offset
// from synthetic IMU + radar body velocity, and gyro-bias calibration at a standstill.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <random>
#include <string>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/estimators/stage1/bias_aware_ekf.h"

namespace mrio {
namespace {

using Vec3 = Eigen::Vector3d;

// Smooth start 0 -> 1 over [0, T] (C1), and its derivative.
double smoothstep(double t, double T) {
  const double s = std::clamp(t / T, 0.0, 1.0);
  return s * s * (3.0 - 2.0 * s);
}
double smoothstepRate(double t, double T) {
  if (t <= 0.0 || t >= T) return 0.0;
  const double s = t / T;
  return 6.0 * s * (1.0 - s) / T;
}

// A ground robot on a level floor that drives off from rest: forward speed u(t) around 1 m/s with
// +-0.3 m/s surges, yaw rate r(t) between 0 and 0.5 rad/s (it turns all the way round several times
// a minute, which is what separates a body-fixed offset from a world-fixed tilt error).
// Body frame: v_b = (u, 0, 0), omega_b = (0, 0, r), specific force f_b = (du/dt, r u, g).
struct GroundMotion {
  static constexpr double kRamp = 4.0;
  double u(double t) const { return smoothstep(t, kRamp) * (1.0 + 0.3 * std::sin(0.4 * t)); }
  double du(double t) const {
    return smoothstepRate(t, kRamp) * (1.0 + 0.3 * std::sin(0.4 * t)) +
           smoothstep(t, kRamp) * 0.12 * std::cos(0.4 * t);
  }
  double r(double t) const { return smoothstep(t, kRamp) * (0.25 + 0.25 * std::sin(0.15 * t)); }
  Vec3 vBody(double t) const { return {u(t), 0.0, 0.0}; }
  Vec3 omega(double t) const { return {0.0, 0.0, r(t)}; }
  Vec3 specificForce(double t) const { return {du(t), r(t) * u(t), kGravity}; }
  Vec3 linearAccelBody(double t) const { return {du(t), r(t) * u(t), 0.0}; }
};

struct Stage1Run {
  double duration = 60.0;
  double imu_rate = 200.0;
  double radar_rate = 10.0;
  std::function<Vec3(double)> accel_bias = [](double) { return Vec3(0.2, -0.15, 0.1); };
  Vec3 gyro_bias = Vec3::Zero();
  // White noise densities of the simulated IMU (ADIS16448 class), and the radar velocity noise.
  double accel_noise = 0.01;  // [m/s^2/sqrt(Hz)] -> 0.14 m/s^2 per 200 Hz sample
  double gyro_noise = 2e-4;   // [rad/s/sqrt(Hz)]
  double radar_sigma = 0.03;  // [m/s] per axis, per 10 Hz slot
  bool radar_updates = true;
  std::uint32_t seed = 11;
  // Called after every radar update with the time and the filter.
  std::function<void(double, const BiasAwareEkf&)> observe;
};

// Initialises as MrioEkf does after a standstill (attitude from the biased specific force at rest,
// so the initial tilt error is b_xy / g ~ 0.025 rad), then runs the motion.
void runStage1(BiasAwareEkf& ekf, const Stage1Run& run) {
  const GroundMotion m;
  std::mt19937 rng(run.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto noise = [&](double sigma) { return Vec3(sigma * n01(rng), sigma * n01(rng), sigma * n01(rng)); };
  const double dt = 1.0 / run.imu_rate;
  const double sa = run.accel_noise / std::sqrt(dt), sg = run.gyro_noise / std::sqrt(dt);
  ekf.initialize(attitudeFromGravity(m.specificForce(0.0) + run.accel_bias(0.0)), Vec3::Zero(), Vec3::Zero(),
                 ekf.options().init_gyro_bias_sigma);
  const int steps = static_cast<int>(std::lround(run.duration * run.imu_rate));
  const int per_radar = static_cast<int>(std::lround(run.imu_rate / run.radar_rate));
  for (int k = 0; k < steps; ++k) {
    const double t_mid = (k + 0.5) * dt;  // the filter holds the input constant over the step
    ekf.propagate(m.specificForce(t_mid) + run.accel_bias(t_mid) + noise(sa),
                  m.omega(t_mid) + run.gyro_bias + noise(sg), dt);
    if ((k + 1) % per_radar == 0) {
      const double t = (k + 1) * dt;
      if (run.radar_updates) {
        const Vec3 z = m.vBody(t) + noise(run.radar_sigma);
        const double s = run.radar_sigma + 0.01;
        ekf.updateBodyVelocity(z, Eigen::Matrix3d::Identity() * s * s, ekf.v_b());
      }
      if (run.observe) run.observe(t, ekf);
    }
  }
}

// Constant offset (0.2, -0.15, 0.1) m/s^2 after 60 s of driving with turns, default tuning. Measured
// error (-0.006, 0.008, 0.002) against the filter's own 1-sigma of (0.017, 0.017, 0.0065) (printed);
// 0.02 m/s^2 per axis is the target, while an estimate of the wrong sign, or none, is off by
// >= 0.1 on some axis.
TEST(Stage1, ConvergesToConstantAccelBias) {
  BiasAwareEkf ekf{Stage1Options{}};
  Stage1Run run;
  double worst_v = 0.0;
  const GroundMotion m;
  run.observe = [&](double t, const BiasAwareEkf& f) {
    if (t > 10.0) worst_v = std::max(worst_v, (f.v_b() - m.vBody(t)).norm());
  };
  runStage1(ekf, run);
  const Vec3 truth(0.2, -0.15, 0.1);
  const Vec3 err = ekf.accelBias() - truth;
  std::cout << "accel bias estimate " << ekf.accelBias().transpose() << ", error " << err.transpose()
            << ", filter sigma " << ekf.accelBiasVariance().cwiseSqrt().transpose() << "\n";
  EXPECT_LT(err.cwiseAbs().maxCoeff(), 0.02);
  // Consistent: within 4 of its own sigmas on every axis.
  EXPECT_LT((err.cwiseAbs().array() / ekf.accelBiasVariance().cwiseSqrt().array()).maxCoeff(), 4.0);
  // Velocity follows the radar (0.03 m/s noise per axis): 0.1 m/s would be a 3-sigma miss on all axes.
  EXPECT_LT(worst_v, 0.1);
  // The attitude stays level (the truth is level): a tilt error would mimic a horizontal offset of
  // g * tilt, so 0.02 m/s^2 of accuracy needs the tilt within ~0.002 rad.
  const Eigen::Matrix3d R = ekf.q_wb().toRotationMatrix();
  EXPECT_LT(std::abs(rollOf(R)), 0.002);
  EXPECT_LT(std::abs(pitchOf(R)), 0.002);
  // Bias-corrected acceleration: the measured specific force minus offset and gravity is the body's
  // linear acceleration, to the offset accuracy.
  const double t_end = run.duration;
  const Vec3 f_meas = m.specificForce(t_end) + truth;
  EXPECT_LT((ekf.correctedAccel(f_meas) - m.linearAccelBody(t_end)).norm(), 0.03);
}

// With the offset frozen at zero (no initial uncertainty, no walk) the same run cannot absorb it:
// the z offset alone leaves 0.1 m/s^2 in the corrected acceleration, and the horizontal offset can
// only hide in a tilt while the robot does not turn. The bias-aware filter brings the RMS error of the
// corrected acceleration below 0.03 m/s^2; the frozen one stays above 0.1.
TEST(Stage1, WithoutBiasEstimationTheCorrectedAccelIsWrong) {
  const GroundMotion m;
  const Vec3 truth(0.2, -0.15, 0.1);
  auto rmsCorrectedAccelError = [&](const Stage1Options& o) {
    BiasAwareEkf ekf(o);
    Stage1Run run;
    double sum = 0.0;
    int n = 0;
    run.observe = [&](double t, const BiasAwareEkf& f) {
      if (t < 40.0) return;
      sum += (f.correctedAccel(m.specificForce(t) + truth) - m.linearAccelBody(t)).squaredNorm();
      ++n;
    };
    runStage1(ekf, run);
    return std::sqrt(sum / n);
  };
  Stage1Options frozen;
  frozen.init_accel_bias_sigma = 1e-9;
  frozen.accel_bias_walk = 1e-12;
  const double good = rmsCorrectedAccelError(Stage1Options{});
  const double bad = rmsCorrectedAccelError(frozen);
  std::cout << "RMS corrected-accel error over the last 20 s: bias-aware " << good
            << " m/s^2, offset frozen at 0 " << bad << " m/s^2\n";
  EXPECT_LT(good, 0.03);
  EXPECT_GT(bad, 0.1);
}

// A ramping offset, 0.005 m/s^2 per second on x and z and -0.005 on y, for 90 s: it moves by 0.45
// m/s^2, ten times faster than the default random walk (2e-3 m/s^3/sqrt(Hz)) expects, so the estimate
// lags by a steady amount instead of converging. The filter is told the simulated IMU's real noise
// (gyro 2.5e-4 rad/s/sqrt(Hz), accel 0.01 m/s^2/sqrt(Hz)), as one would configure it from the data
// sheet. Measured over the last 30 s: z lags by ~0.036 m/s^2 (~7 s of ramp; z is observed directly
// against the known gravity), x and y by up to ~0.14 (they are only told apart from a tilt as the
// robot turns, half a turn takes ~12 s here, and the tilt absorbs part of the ramp meanwhile). The
// bounds 0.08 (z) and 0.2 (x, y) hold that lag with margin, while a filter that stops adapting ends
// 0.45 off; the estimate must also have moved by most of the ramp. With the default gyro_noise of
// 2e-3 the x/y lag grows to ~0.24 (tilt wanders faster in the model) but stays bounded.
TEST(Stage1, TracksRampingAccelBias) {
  Stage1Options o;
  o.gyro_noise = 2.5e-4;
  o.accel_noise = 0.01;
  BiasAwareEkf ekf(o);
  Stage1Run run;
  run.duration = 90.0;
  const Vec3 b0(0.1, -0.05, 0.05), rate(0.005, -0.005, 0.005);
  run.accel_bias = [=](double t) { return Vec3(b0 + rate * t); };
  Vec3 worst = Vec3::Zero();
  run.observe = [&](double t, const BiasAwareEkf& f) {
    if (t >= 60.0) worst = worst.cwiseMax((f.accelBias() - run.accel_bias(t)).cwiseAbs());
  };
  runStage1(ekf, run);
  std::cout << "ramping bias: worst error per axis over the last 30 s " << worst.transpose()
            << " m/s^2; final " << ekf.accelBias().transpose() << ", truth "
            << run.accel_bias(run.duration).transpose() << "\n";
  EXPECT_LT(worst.x(), 0.2);
  EXPECT_LT(worst.y(), 0.2);
  EXPECT_LT(worst.z(), 0.08);
  // It did follow: the final estimate moved by most of the 0.78 m/s^2 (norm) of the ramp.
  EXPECT_GT((ekf.accelBias() - b0).dot(rate.normalized()), 0.75 * rate.norm() * run.duration);
}

// Standstill: the zero-velocity update holds v = 0 and the zero-rate update (mean gyro over the slot)
// calibrates the gyro bias, including the yaw axis that nothing else observes at rest. Gyro white
// noise 2e-4 rad/s/sqrt(Hz) averaged over 10 s leaves 6e-5 rad/s; 3e-4 is 5 sigma, against a bias of
// up to 5e-3 rad/s. Without zero-rate updates the yaw-axis bias stays at its initial 0 (error 3e-3).
TEST(Stage1, ZeroVelocityAndZeroRateRecoverGyroBiasAtStandstill) {
  const Vec3 gyro_bias(0.004, -0.005, 0.003), accel_bias(0.05, -0.03, 0.02);
  auto run = [&](bool zero_rate) {
    Stage1Options o;
    BiasAwareEkf ekf(o);
    std::mt19937 rng(21);
    std::normal_distribution<double> n01(0.0, 1.0);
    const double dt = 0.005, sg = 2e-4 / std::sqrt(dt), sa = 0.01 / std::sqrt(dt);
    // Tilted 5 deg in roll and pitch, standing still.
    const Eigen::Matrix3d R_wb = rotationFromRpy(5.0 * kRadPerDeg, -5.0 * kRadPerDeg, 0.3);
    const Vec3 f = R_wb.transpose() * (-gravityWorld());
    ekf.initialize(attitudeFromGravity(f + accel_bias), Vec3::Zero(), Vec3::Zero(), 0.01);
    Vec3 gyro_sum = Vec3::Zero();
    int n = 0;
    for (int k = 1; k <= 2000; ++k) {  // 10 s at 200 Hz
      const Vec3 g = gyro_bias + sg * Vec3(n01(rng), n01(rng), n01(rng));
      const Vec3 a = f + accel_bias + sa * Vec3(n01(rng), n01(rng), n01(rng));
      ekf.propagate(a, g, dt);
      gyro_sum += g;
      ++n;
      if (k % 20 == 0) {
        ekf.updateZeroVelocity();
        if (zero_rate) ekf.updateZeroRate(gyro_sum / n, n);
        gyro_sum.setZero();
        n = 0;
      }
    }
    return ekf;
  };
  const BiasAwareEkf with = run(true);
  const BiasAwareEkf without = run(false);
  std::cout << "gyro bias with zero-rate updates " << with.gyroBias().transpose() << ", without "
            << without.gyroBias().transpose() << ", truth " << gyro_bias.transpose() << "\n";
  EXPECT_LT((with.gyroBias() - gyro_bias).cwiseAbs().maxCoeff(), 3e-4);
  EXPECT_LT(with.v_w().norm(), 0.01);  // zero_velocity_sigma
  EXPECT_GT(std::abs(without.gyroBias().z() - gyro_bias.z()), 2e-3);
  // The bias variance shrank from the initial 0.01^2 on every axis.
  const Eigen::Matrix3d P_bg = with.covariance().block<3, 3>(BiasAwareEkf::kBg, BiasAwareEkf::kBg);
  EXPECT_LT(P_bg.diagonal().maxCoeff(), 1e-7);
}

// The innovation gate rejects a wild measurement, and a run of rejections hands control back to the
// radar (max_gated_in_row), so a filter that is off cannot lock itself out.
TEST(Stage1, VelocityGateRejectsOutlierAndRecoversAfterARun) {
  Stage1Options o;
  BiasAwareEkf ekf(o);
  ekf.initialize(Eigen::Quaterniond::Identity(), Vec3::Zero(), Vec3::Zero(), 0.01);
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity() * 0.04 * 0.04;
  double nis = 0.0;
  EXPECT_TRUE(ekf.updateBodyVelocity(Vec3(0.01, 0.0, 0.0), R, ekf.v_b(), &nis));
  EXPECT_LT(nis, o.velocity_gate_chi2);
  for (int i = 0; i < o.max_gated_in_row; ++i)
    EXPECT_FALSE(ekf.updateBodyVelocity(Vec3(3.0, 0.0, 0.0), R, ekf.v_b(), &nis)) << "rejection " << i;
  EXPECT_GT(nis, o.velocity_gate_chi2);
  EXPECT_LT(ekf.v_b().norm(), 0.05);  // the rejected ones changed nothing
  EXPECT_TRUE(ekf.updateBodyVelocity(Vec3(3.0, 0.0, 0.0), R, ekf.v_b()));
  EXPECT_GT(ekf.v_b().x(), 1.0);
  // A good one after the run is accepted again.
  EXPECT_TRUE(ekf.updateBodyVelocity(ekf.v_b(), R, ekf.v_b()));
}

// Rejected measurements that disagree with each other (a turn on the spot that leaves mostly people
// and ghosts) say the radar is off, not the filter: however long the run, none of them is taken.
TEST(Stage1, VelocityGateTakesARunOnlyWhenItAgreesWithItself) {
  Stage1Options o;
  BiasAwareEkf ekf(o);
  ekf.initialize(Eigen::Quaterniond::Identity(), Vec3::Zero(), Vec3::Zero(), 0.01);
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity() * 0.04 * 0.04;
  for (int i = 0; i < 4 * o.max_gated_in_row; ++i) {
    const Vec3 z = (i % 2 == 0 ? 1.0 : -1.0) * Vec3(2.0, 1.0, -1.0);
    EXPECT_FALSE(ekf.updateBodyVelocity(z, R, ekf.v_b())) << "scattered rejection " << i;
  }
  EXPECT_LT(ekf.v_b().norm(), 0.05);
}

// Standstill pseudo-measurements are gated. With a calibrated gyro bias (sigma ~1e-4 rad/s), a slot
// whose mean rate is 4e-3 rad/s above it (a slow pivot, under the detector's 5e-3 threshold) is
// 13 sigma off and must not reach the bias; one at 1e-4 rad/s passes. Likewise zero velocity while
// the filter is sure it rolls at 0.1 m/s (a robot coasting to a stop below the radar's Doppler bin).
TEST(Stage1, StandstillGateKeepsSlowTurnsAndCreepOutOfTheBias) {
  Stage1Options o;
  BiasAwareEkf ekf(o);
  const Vec3 b_g(1e-3, -2e-3, 5e-4);
  ekf.initialize(Eigen::Quaterniond::Identity(), Vec3::Zero(), b_g, 1e-4);
  const int n = 20;  // samples per slot
  const BiasAwareEkf::StandstillUpdate slow_turn = ekf.updateStandstill(b_g + Vec3(0.0, 0.0, 4e-3), n);
  EXPECT_TRUE(slow_turn.velocity);
  EXPECT_FALSE(slow_turn.rate);
  EXPECT_LT((ekf.gyroBias() - b_g).norm(), 1e-9);
  const BiasAwareEkf::StandstillUpdate quiet = ekf.updateStandstill(b_g + Vec3(0.0, 0.0, 1e-4), n);
  EXPECT_TRUE(quiet.velocity && quiet.rate);

  BiasAwareEkf rolling(o);
  rolling.initialize(Eigen::Quaterniond::Identity(), Vec3(0.1, 0.0, 0.0), b_g, 1e-4);
  for (int i = 0; i < 10; ++i)
    rolling.updateBodyVelocity(Vec3(0.1, 0.0, 0.0), Eigen::Matrix3d::Identity() * 1e-4, rolling.v_b());
  const BiasAwareEkf::StandstillUpdate creep = rolling.updateStandstill(b_g, n);
  EXPECT_FALSE(creep.velocity);
  EXPECT_NEAR(rolling.v_b().x(), 0.1, 0.01);
  // A filter that insists on motion through a long standstill is off: the run is taken after the limit.
  bool taken = false;
  for (int i = 0; i < o.zero_velocity_max_gated_in_row && !taken; ++i)
    taken = rolling.updateStandstill(b_g, n).velocity;
  EXPECT_TRUE(taken);
  // One update of sigma 0.01 m/s against the filter's ~0.003 m/s moves it ~10 % of the way.
  EXPECT_LT(rolling.v_b().x(), 0.095);
}

// "In a row" means consecutive slots: gated standstill attempts scattered over a drive (one false
// standstill per dropped radar frame) with slots between them that made no attempt must never add up
// to a forced zero velocity. Counted across the gaps, the sixth one stopped a cruising robot. Nor is
// a consecutive run forced while the filter is clearly moving.
TEST(Stage1, ScatteredGatedStandstillsAreNotARun) {
  Stage1Options o;
  BiasAwareEkf rolling(o);
  const Vec3 b_g(1e-3, -2e-3, 5e-4);
  rolling.initialize(Eigen::Quaterniond::Identity(), Vec3(0.5, 0.0, 0.0), b_g, 1e-4);
  for (int i = 0; i < 10; ++i)
    rolling.updateBodyVelocity(Vec3(0.5, 0.0, 0.0), Eigen::Matrix3d::Identity() * 1e-4, rolling.v_b());
  for (int i = 0; i < 4 * o.zero_velocity_max_gated_in_row; ++i) {
    EXPECT_FALSE(rolling.updateGatedZeroVelocity()) << "attempt " << i;
    rolling.endStandstillAttempts();  // the next slots were not standstills
  }
  EXPECT_NEAR(rolling.v_b().x(), 0.5, 1e-9);
  // Consecutive at 0.5 m/s, above zero_velocity_max_forced_speed, they are not forced either: a stop
  // would have shown in the IMU, so it is the radars that are blind (a lone side radar along a
  // featureless wall). Measured before: that radar's 0.7 s blind spell stopped the filter, 0.90 m.
  for (int i = 0; i < 4 * o.zero_velocity_max_gated_in_row; ++i)
    EXPECT_FALSE(rolling.updateGatedZeroVelocity()) << "consecutive attempt " << i;
  EXPECT_NEAR(rolling.v_b().x(), 0.5, 1e-9);
  // With that speed raised, the run is forced after the limit (as below it by default:
  // StandstillGateKeepsSlowTurnsAndCreepOutOfTheBias).
  Stage1Options forcing = o;
  forcing.zero_velocity_max_forced_speed = 1.0;
  BiasAwareEkf fast(forcing);
  fast.initialize(Eigen::Quaterniond::Identity(), Vec3(0.5, 0.0, 0.0), b_g, 1e-4);
  for (int i = 0; i < 10; ++i)
    fast.updateBodyVelocity(Vec3(0.5, 0.0, 0.0), Eigen::Matrix3d::Identity() * 1e-4, fast.v_b());
  bool taken = false;
  for (int i = 0; i <= forcing.zero_velocity_max_gated_in_row && !taken; ++i)
    taken = fast.updateGatedZeroVelocity();
  EXPECT_TRUE(taken);
}

// The measurement model v_b = R_wb^T v_w in a rotated attitude: a body-velocity update on a filter
// facing 90 deg left moves the *world* velocity along world +y.
TEST(Stage1, BodyVelocityUpdateUsesTheAttitude) {
  BiasAwareEkf ekf{Stage1Options{}};
  ekf.initialize(Eigen::Quaterniond(rotationFromRpy(0.0, 0.0, M_PI / 2.0)), Vec3::Zero(), Vec3::Zero(), 0.01);
  for (int i = 0; i < 20; ++i)
    ekf.updateBodyVelocity(Vec3(1.0, 0.0, 0.0), Eigen::Matrix3d::Identity() * 1e-4, ekf.v_b());
  EXPECT_NEAR(ekf.v_w().y(), 1.0, 0.01);
  EXPECT_NEAR(ekf.v_w().x(), 0.0, 0.01);
  EXPECT_NEAR(ekf.v_b().x(), 1.0, 0.01);
}

// A zero-velocity update states v_w = 0; it must not rotate the filter through the attitude Jacobian
// of its current (wrong) velocity, as the body-frame form R^T v_w = 0 does. With a fresh P (attitude
// uncorrelated with velocity) the attitude stays put to rounding, while the velocity is pulled in.
// Measured with the body-frame form: a 0.1 m/s braking innovation on a pitched, turned filter moved
// the attitude by ~1e-3 rad (on the simulated slope runs, ~1 deg of yaw at every stop).
TEST(Stage1, ZeroVelocityUpdateDoesNotRotateAnUncorrelatedAttitude) {
  for (const bool explicit_sigma : {false, true}) {
    BiasAwareEkf ekf{Stage1Options{}};
    const Eigen::Quaterniond q0(rotationFromRpy(0.05, -0.25, 0.6));
    ekf.initialize(q0, Vec3(0.08, 0.06, 0.03), Vec3::Zero(), 0.01);
    if (explicit_sigma) {
      ekf.updateZeroVelocity(0.01);
    } else {
      ekf.updateZeroVelocity();
    }
    EXPECT_LT(ekf.q_wb().angularDistance(q0), 1e-12);
    EXPECT_LT(ekf.v_w().norm(), 0.01);
  }
}

// AHRS roll/pitch (updateTilt): a filter started 3 deg off in roll and pitch at rest is pulled to the
// AHRS attitude; its yaw, which an AHRS without magnetometer cannot tell, is left alone. 50 updates of
// 0.01 rad each average to ~1.4e-3 rad against the 0.02 rad prior; 0.005 rad bounds that, while a
// sign error in H would push the tilt further out (> 0.05 rad).
TEST(Stage1, AhrsTiltUpdateCorrectsRollPitchNotYaw) {
  BiasAwareEkf ekf{Stage1Options{}};
  const Eigen::Matrix3d R_true = rotationFromRpy(0.1, -0.05, 1.0);
  const Eigen::Matrix3d R_init = rotationFromRpy(0.1 + 3.0 * kRadPerDeg, -0.05 - 3.0 * kRadPerDeg, 1.0);
  ekf.initialize(Eigen::Quaterniond(R_init), Vec3::Zero(), Vec3::Zero(), 0.01);
  // The AHRS reports the true tilt with a wrong (drifted) yaw.
  const Eigen::Quaterniond q_ahrs(rotationFromRpy(0.1, -0.05, 2.5));
  for (int i = 0; i < 50; ++i) ekf.updateTilt(q_ahrs, 0.01);
  const Eigen::Matrix3d R = ekf.q_wb().toRotationMatrix();
  EXPECT_NEAR(rollOf(R), 0.1, 0.005);
  EXPECT_NEAR(pitchOf(R), -0.05, 0.005);
  EXPECT_NEAR(yawOf(R), 1.0, 0.005);
  // The up direction in the body now agrees with the AHRS's.
  EXPECT_LT(((ekf.q_wb().conjugate() * Vec3::UnitZ()) - R_true.transpose() * Vec3::UnitZ()).norm(), 0.005);
}

// Pure propagation against the analytic motion, noise and bias free: the filter integrates the
// specific force with gravity removed (a sign error in g or in the bias term gives metres per second).
// A gyro bias the start's calibration got wrong by 5e-4 rad/s (the filter told so) turns the heading
// by ~1.7 deg over a minute of driving, and Stage II, integrating its position with that heading,
// drifts sideways. The standstill's zero-rate update reveals the bias; the filter's heading jumps
// back through its own covariance, and the position Stage II lost goes with it through the tracked
// cross-covariance (position_coupling). Measured: 0.33 m off before, 0.046 m after the hand-over
// (printed). A hand-over of the wrong sign doubles the error and none leaves it.
TEST(Stage1, AStandstillsGyroCalibrationHandsStageIIThePositionItsHeadingCost) {
  const Vec3 gyro_bias(0.0, 0.0, 5e-4);
  auto drive = [&](const std::string& coupling, Eigen::Vector2d* error_before, Eigen::Vector2d* handed) {
    Stage1Options o;
    o.init_gyro_bias_sigma = 5e-4;
    o.position_coupling = coupling;
    BiasAwareEkf ekf(o);
    Stage1Run run;
    run.gyro_bias = gyro_bias;
    const GroundMotion m;
    Eigen::Vector2d p_est = Eigen::Vector2d::Zero(), p_true = Eigen::Vector2d::Zero();
    double yaw_true = 0.0, t_last = 0.0;
    run.observe = [&](double t, const BiasAwareEkf& f) {
      // Stage II's integration p += R_wb v_b dt with the filter's attitude, against the truth's.
      constexpr int kSub = 100;
      const double h = (t - t_last) / kSub;
      for (int i = 0; i < kSub; ++i) {
        const double tm = t_last + (i + 0.5) * h;
        yaw_true += m.r(tm) * h;
        p_true += m.u(tm) * Eigen::Vector2d(std::cos(yaw_true), std::sin(yaw_true)) * h;
      }
      p_est += (f.q_wb() * m.vBody(t)).head<2>() * (t - t_last);
      t_last = t;
    };
    runStage1(ekf, run);
    *error_before = p_est - p_true;
    // A long standstill: the mean of 8000 gyro samples is the bias to 3e-5 rad/s.
    ekf.updateZeroRate(gyro_bias, 8000, 2.8e-3);
    *handed = ekf.takePositionCorrection();
    EXPECT_EQ(ekf.takePositionCorrection(), Eigen::Vector2d::Zero());  // handed over once
    return ekf;
  };
  Eigen::Vector2d before, handed, before_off, handed_off;
  const BiasAwareEkf coupled = drive("zero_rate", &before, &handed);
  const BiasAwareEkf uncoupled = drive("off", &before_off, &handed_off);
  const Eigen::Vector2d after = before + handed;  // p_est + correction - p_true
  std::cout << "Stage II position error before the standstill " << before.transpose() << " (" << before.norm()
            << " m), handed over " << handed.transpose() << ", after " << after.norm() << " m\n";
  EXPECT_GT(before.norm(), 0.25);
  EXPECT_LT(after.norm(), 0.2 * before.norm());
  // The coupling only watches: the filter's own estimate is the same without it.
  EXPECT_EQ(handed_off, Eigen::Vector2d::Zero());
  EXPECT_TRUE(uncoupled.positionCrossCovariance().isZero(0.0));
  // The position error is correlated with the yaw-rate bias (column kBg + 2) after a minute of driving.
  EXPECT_GT(coupled.positionCrossCovariance().col(BiasAwareEkf::kBg + 2).norm(), 0.0);
  EXPECT_EQ(before_off, before);
  EXPECT_TRUE(coupled.gyroBias() == uncoupled.gyroBias());
  EXPECT_TRUE(coupled.q_wb().coeffs() == uncoupled.q_wb().coeffs());
  Stage1Options bad;
  bad.position_coupling = "sometimes";
  EXPECT_NE(bad.validate(), "");
}

TEST(Stage1, PropagationIntegratesSpecificForceWithGravity) {
  BiasAwareEkf ekf{Stage1Options{}};
  Stage1Run run;
  run.duration = 20.0;
  run.accel_bias = [](double) { return Vec3::Zero(); };
  run.accel_noise = 1e-12;
  run.gyro_noise = 1e-12;
  run.radar_updates = false;
  const GroundMotion m;
  double worst = 0.0;
  run.observe = [&](double t, const BiasAwareEkf& f) {
    worst = std::max(worst, (f.v_b() - m.vBody(t)).norm());
  };
  runStage1(ekf, run);
  // Midpoint inputs at 200 Hz: the integration error is second order, ~1e-5 m/s over 20 s.
  EXPECT_LT(worst, 1e-3);
  EXPECT_LT(std::abs(ekf.v_w().z()), 1e-6);
  EXPECT_STREQ(Stage1Options{}.validate().c_str(), "");
  Stage1Options bad;
  bad.accel_noise = 0.0;
  EXPECT_NE(bad.validate(), "");
}

}  // namespace
}  // namespace mrio
