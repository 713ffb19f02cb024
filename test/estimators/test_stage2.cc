// Stage II, the pose EKFs: holding position at a standstill, integrating straight lines and circles,
// the velocity gate.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "mrio/core/so3.h"
#include "mrio/estimators/stage2/pose_ekf.h"

namespace mrio {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
constexpr double kDt = 0.005;  // 200 Hz IMU

// Standstill for 30 s: the corrected acceleration is zero up to white noise (0.02 m/s^2 per sample,
// Stage I's residual), zero-velocity updates at 10 Hz. Integrated without the updates the same noise
// walks the position by ~0.18 m (checked: > 5 cm), with them the drift stays below 1 mm (measured
// 0.47 mm in 3d, 0.15 mm in 2d): velocity errors between two updates are ~0.02 * 0.005 * sqrt(20) ~
// 5e-4 m/s, i.e. ~2e-5 m per 0.1 s, a random walk of ~0.35 mm over 300 updates, part of which the
// updates take back through the position-velocity correlation.
TEST(Stage2, PoseEkf3dHoldsPositionWithZeroVelocityUpdates) {
  const Vec3 p0(1.0, -2.0, 0.5);
  const Mat3 R_wb = rotationFromRpy(0.05, -0.1, 2.0);
  auto run = [&](bool zupt) {
    PoseEkf3d ekf{Stage2Options{}};
    ekf.initialize(p0, Vec3::Zero(), 0.05);
    std::mt19937 rng(31);
    std::normal_distribution<double> n01(0.0, 0.02);
    for (int k = 1; k <= 6000; ++k) {
      ekf.propagate(Vec3(n01(rng), n01(rng), n01(rng)), Vec3::Zero(), R_wb, kDt);
      if (zupt && k % 20 == 0) ekf.updateZeroVelocity();
    }
    return ekf;
  };
  const PoseEkf3d held = run(true), free = run(false);
  std::cout << "3d standstill drift over 30 s: with zero-velocity updates " << (held.p_w() - p0).norm()
            << " m, without " << (free.p_w() - p0).norm() << " m\n";
  EXPECT_LT((held.p_w() - p0).norm(), 1e-3);
  EXPECT_LT(held.v_b().norm(), 1e-3);
  EXPECT_GT((free.p_w() - p0).norm(), 0.05);
  // Exactly zero input: exactly no motion.
  PoseEkf3d exact{Stage2Options{}};
  exact.initialize(p0, Vec3::Zero(), 0.05);
  for (int k = 1; k <= 6000; ++k) {
    exact.propagate(Vec3::Zero(), Vec3(0.0, 0.0, 0.3), R_wb, kDt);
    if (k % 20 == 0) exact.updateZeroVelocity();
  }
  EXPECT_LT((exact.p_w() - p0).norm(), 1e-12);
}

TEST(Stage2, PoseEkf2dHoldsPositionWithZeroVelocityUpdates) {
  auto run = [&](bool zupt) {
    PoseEkf2d ekf{Stage2Options{}};
    ekf.initialize(3.0, 4.0, 0.0, 0.7, 0.05);
    std::mt19937 rng(32);
    std::normal_distribution<double> n01(0.0, 0.02);
    for (int k = 1; k <= 6000; ++k) {
      ekf.propagate(n01(rng), 0.0, 1.0, kDt);
      if (zupt && k % 20 == 0) ekf.updateZeroVelocity();
    }
    return ekf;
  };
  const PoseEkf2d held = run(true), free = run(false);
  const double d_held = std::hypot(held.state()(0) - 3.0, held.state()(1) - 4.0);
  const double d_free = std::hypot(free.state()(0) - 3.0, free.state()(1) - 4.0);
  std::cout << "2d standstill drift over 30 s: with zero-velocity updates " << d_held << " m, without "
            << d_free << " m\n";
  EXPECT_LT(d_held, 1e-3);
  EXPECT_LT(std::abs(held.speed()), 1e-3);
  EXPECT_GT(d_free, 0.05);
  EXPECT_NEAR(held.yaw(), 0.7, 1e-12);
}

// Constant body velocity 1 m/s for 10 s in an attitude with roll, pitch and yaw: the position moves
// by R_wb * (10, 0, 0). The inputs are exact, so the result is exact to round-off (1e-9); using R^T
// instead of R, or a body/world mix-up, is off by metres.
TEST(Stage2, PoseEkf3dIntegratesStraightLine) {
  const Mat3 R_wb = rotationFromRpy(0.1, -0.2, 0.5);
  PoseEkf3d ekf{Stage2Options{}};
  const Vec3 p0(0.5, 0.5, 0.0), v_b(1.0, 0.0, 0.0);
  ekf.initialize(p0, v_b, 0.05);
  for (int k = 1; k <= 2000; ++k) {
    ekf.propagate(Vec3::Zero(), Vec3::Zero(), R_wb, kDt);
    if (k % 20 == 0) {
      EXPECT_TRUE(ekf.updateBodyVelocity(v_b, Mat3::Identity() * 1e-4, ekf.v_b()));
    }
  }
  EXPECT_LT((ekf.p_w() - (p0 + R_wb * Vec3(10.0, 0.0, 0.0))).norm(), 1e-9);
  EXPECT_LT((ekf.v_b() - v_b).norm(), 1e-12);
}

// A circle of radius 5 m at 0.5 m/s (yaw rate 0.1 rad/s) for one full turn (62.8 s), 3d: attitude
// from outside (Rz(omega t), taken at mid-step as Stage I's midpoint integration would), body
// acceleration is the centripetal (0, v omega, 0) and the filter must cancel it with -omega x v to
// keep v_b = (0.5, 0, 0). Mid-step attitude makes the integration second order: ~1e-6 m of error over
// the turn; 1 mm leaves margin. A dropped or sign-flipped omega x v term leaves 0.05 m/s^2 uncancelled:
// metres of error.
TEST(Stage2, PoseEkf3dIntegratesCircle) {
  const double v = 0.5, w = 0.1, r = v / w;
  const int steps = static_cast<int>(std::lround(2.0 * M_PI / w / kDt));
  PoseEkf3d ekf{Stage2Options{}};
  ekf.initialize(Vec3::Zero(), Vec3(v, 0.0, 0.0), 0.05);
  double worst = 0.0;
  for (int k = 1; k <= steps; ++k) {
    const Mat3 R_mid = rotationFromRpy(0.0, 0.0, w * (k - 0.5) * kDt);
    ekf.propagate(Vec3(0.0, v * w, 0.0), Vec3(0.0, 0.0, w), R_mid, kDt);
    const double t = k * kDt;
    const Vec3 truth(r * std::sin(w * t), r * (1.0 - std::cos(w * t)), 0.0);
    worst = std::max(worst, (ekf.p_w() - truth).norm());
  }
  std::cout << "3d circle: worst position error " << worst << " m\n";
  EXPECT_LT(worst, 1e-3);
  EXPECT_LT((ekf.v_b() - Vec3(v, 0.0, 0.0)).norm(), 1e-9);
}

// The same circle in 2d with the yaw rate: the 2d propagation steps the position with the yaw at the
// start of the step (first order), so the path is the true circle rotated about its start point by
// half a step, omega * dt / 2 = 2.5e-4 rad: up to 2 r * 2.5e-4 = 2.5 mm on the far side; 4 mm holds
// it. Turning the wrong way, or swapping sin and cos, is off by up to 10 m. The yaw closes the turn.
TEST(Stage2, PoseEkf2dIntegratesCircle) {
  const double v = 0.5, w = 0.1, r = v / w;
  const int steps = static_cast<int>(std::lround(2.0 * M_PI / w / kDt));
  PoseEkf2d ekf{Stage2Options{}};
  ekf.initialize(0.0, 0.0, v, 0.0, 0.05);
  double worst = 0.0;
  for (int k = 1; k <= steps; ++k) {
    ekf.propagate(0.0, w, 1.0, kDt);
    if (k % 20 == 0) {
      EXPECT_TRUE(ekf.updateSpeed(v, 0.03 * 0.03));
    }
    const double t = k * kDt;
    worst = std::max(worst, std::hypot(ekf.state()(0) - r * std::sin(w * t),
                                       ekf.state()(1) - r * (1.0 - std::cos(w * t))));
  }
  std::cout << "2d circle: worst position error " << worst << " m\n";
  EXPECT_LT(worst, 4e-3);
  EXPECT_NEAR(std::abs(wrapAngle(ekf.yaw() - w * steps * kDt)), 0.0, 1e-9);
  EXPECT_NEAR(ekf.speed(), v, 1e-12);
}

// 2d straight line up a slope: with cos(pitch) = 0.8 of the forward axis horizontal, 10 s at 1 m/s
// cover 8 m on the ground plane, along the yaw; the forward acceleration integrates into the speed.
TEST(Stage2, PoseEkf2dStraightLineOnASlopeAndAcceleration) {
  PoseEkf2d ekf{Stage2Options{}};
  ekf.initialize(1.0, 2.0, 1.0, M_PI / 2.0, 0.05);
  for (int k = 1; k <= 2000; ++k) ekf.propagate(0.0, 0.0, 0.8, kDt);
  EXPECT_NEAR(ekf.state()(0), 1.0, 1e-9);
  EXPECT_NEAR(ekf.state()(1), 2.0 + 8.0, 1e-9);
  // From rest, 0.2 m/s^2 for 5 s.
  PoseEkf2d acc{Stage2Options{}};
  acc.initialize(0.0, 0.0, 0.0, 0.0, 0.05);
  for (int k = 1; k <= 1000; ++k) acc.propagate(0.2, 0.0, 1.0, kDt);
  EXPECT_NEAR(acc.speed(), 1.0, 1e-12);
  // Euler: position = sum v_k dt with v_k = 0.2 k dt before the step: 2.5 - 0.5 * 0.2 * 5 * dt = 2.4975.
  EXPECT_NEAR(acc.state()(0), 2.4975, 1e-9);
}

// The yaw update pulls the heading across the +-pi seam the short way.
TEST(Stage2, PoseEkf2dYawUpdateWrapsAroundPi) {
  PoseEkf2d ekf{Stage2Options{}};
  ekf.initialize(0.0, 0.0, 0.0, 3.1, 0.05);
  for (int k = 0; k < 200; ++k) ekf.propagate(0.0, 0.0, 1.0, kDt);  // grows the yaw variance
  ekf.updateYaw(-3.1, 1e-8);
  EXPECT_NEAR(std::abs(ekf.yaw()), 3.1, 1e-3);
  EXPECT_GT(std::abs(ekf.yaw()), 3.0);
}

// Gates: a wild velocity is rejected, a run of max_gated_in_row rejections hands control back, and the
// zero-velocity update is never gated.
// A radar that reads 0.05 m/s upwards too much (a 3 deg pitch error of its mount at 1 m/s, about
// what the shared real bag shows) walks the height 3 m in 60 s. A barometer at 10 Hz (0.2 m per slot,
// white) holds it; the filter settles where the two pull equally (the radar is trusted to 0.03 m/s):
// measured 0.33 m at the end, a few readings gated on the way (23 of 600). 0.5 m leaves margin, while
// a sign error in the update (or none) ends metres off.
// The level rig does not couple height into x.
TEST(Stage2, PoseEkf3dBarometerHoldsTheHeightAgainstABiasedRadar) {
  int gated = 0;
  const auto run = [&gated](bool baro) {
    PoseEkf3d ekf{Stage2Options{}};
    const Vec3 v_b(1.0, 0.0, 0.0), radar_bias(0.0, 0.0, 0.05);
    ekf.initialize(Vec3::Zero(), v_b, 0.05);
    std::mt19937 rng(5);
    std::normal_distribution<double> baro_noise(0.0, 0.2);
    for (int k = 1; k <= 12000; ++k) {
      ekf.propagate(Vec3::Zero(), Vec3::Zero(), Mat3::Identity(), kDt);
      if (k % 20 != 0) continue;
      ekf.updateBodyVelocity(v_b + radar_bias, Mat3::Identity() * 1e-3, ekf.v_b());
      if (baro && !ekf.updateHeight(baro_noise(rng), 0.2 * 0.2, 10.83)) ++gated;
    }
    return ekf;
  };
  const PoseEkf3d with = run(true), without = run(false);
  std::cout << "height after 60 s with a 0.05 m/s radar bias: barometer " << with.p_w().z() << " m, none "
            << without.p_w().z() << " m; " << gated << " of 600 barometer updates gated\n";
  EXPECT_GT(without.p_w().z(), 2.5);
  EXPECT_LT(std::abs(with.p_w().z()), 0.5);
  EXPECT_NEAR(with.p_w().x(), 60.0, 1e-6);
}

// The height gate: a reading 20 m off (a door slamming in a ventilated tunnel) is refused; a run of
// max_gated_in_row refusals that agree with each other means the filter is off and the next is taken.
// 10 s without a velocity update first, so the height is uncertain to ~1 m and an update moves it.
TEST(Stage2, BarometerGateAndRecovery) {
  Stage2Options o;
  PoseEkf3d ekf(o);
  ekf.initialize(Vec3::Zero(), Vec3::Zero(), 0.05);
  for (int k = 0; k < 2000; ++k) ekf.propagate(Vec3::Zero(), Vec3::Zero(), Mat3::Identity(), kDt);
  ASSERT_GT(ekf.covariance()(2, 2), 0.25);
  for (int i = 0; i < o.max_gated_in_row; ++i) EXPECT_FALSE(ekf.updateHeight(20.0, 0.04, 10.83));
  EXPECT_EQ(ekf.p_w().z(), 0.0);
  EXPECT_TRUE(ekf.updateHeight(20.0, 0.04, 10.83));
  EXPECT_GT(ekf.p_w().z(), 10.0);
  PoseEkf3d ungated(o);
  ungated.initialize(Vec3::Zero(), Vec3::Zero(), 0.05);
  EXPECT_TRUE(ungated.updateHeight(20.0, 0.04, 0.0));  // gate off
}

TEST(Stage2, VelocityGatesAndRecovery) {
  Stage2Options o;
  PoseEkf3d e3(o);
  e3.initialize(Vec3::Zero(), Vec3::Zero(), 0.05);
  const Mat3 R = Mat3::Identity() * 0.04 * 0.04;
  for (int i = 0; i < o.max_gated_in_row; ++i)
    EXPECT_FALSE(e3.updateBodyVelocity(Vec3(3.0, 0, 0), R, e3.v_b()));
  EXPECT_EQ(e3.v_b(), Vec3::Zero());
  EXPECT_TRUE(e3.updateBodyVelocity(Vec3(3.0, 0, 0), R, e3.v_b()));
  EXPECT_GT(e3.v_b().x(), 1.0);
  e3.updateZeroVelocity();  // never gated, however far off
  EXPECT_LT(e3.v_b().x(), 1.0);

  PoseEkf2d e2(o);
  e2.initialize(0.0, 0.0, 0.0, 0.0, 0.05);
  for (int i = 0; i < o.max_gated_in_row; ++i) EXPECT_FALSE(e2.updateSpeed(3.0, 0.04 * 0.04));
  EXPECT_EQ(e2.speed(), 0.0);
  EXPECT_TRUE(e2.updateSpeed(3.0, 0.04 * 0.04));
  EXPECT_GT(e2.speed(), 1.0);
  const double before = e2.speed();
  e2.updateZeroVelocity();
  EXPECT_LT(e2.speed(), before);

  // Late measurements: the innovation is against the prediction at measurement time, applied now.
  PoseEkf3d late(o);
  late.initialize(Vec3::Zero(), Vec3(1.0, 0.0, 0.0), 0.05);
  const Vec3 v_then(0.9, 0.0, 0.0);  // the filter said 0.9 when the radar measured 0.9: no news
  EXPECT_TRUE(late.updateBodyVelocity(Vec3(0.9, 0.0, 0.0), R, v_then));
  EXPECT_NEAR(late.v_b().x(), 1.0, 1e-12);

  EXPECT_EQ(Stage2Options{}.validate(), "");
  Stage2Options bad;
  bad.mode = "4d";
  EXPECT_NE(bad.validate().find("mode"), std::string::npos);
}

}  // namespace
}  // namespace mrio
