// The ground-robot constraint: the check that decides whether the platform is one, and what Stage II
// does with it.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "mrio/estimators/common/nonholonomic.h"
#include "mrio/estimators/stage2/pose_ekf.h"

namespace mrio {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

/// `n` radar solves of a body moving at 0.5 m/s along x with sideways / vertical velocities of
/// the given spread, each with the 0.045 m/s per-axis sigma of a six-radar solve.
NonHolonomicCheck feed(const NonHolonomicOptions& o, int n, double lateral_spread, double vertical_spread) {
  NonHolonomicCheck check(o);
  std::mt19937 rng(3);
  std::normal_distribution<double> lat(0.0, lateral_spread), vert(0.0, vertical_spread);
  for (int i = 0; i < n; ++i)
    check.addRadar(Vec3(0.5, lat(rng), vert(rng)), Mat3::Identity() * 0.045 * 0.045, 0.0);
  return check;
}

// A ground robot's radar sees its own noise sideways and vertically (NIS ~1 with the radar's
// sigma plus the constraint's); a handheld rig swaying by 0.3 m/s sideways and bobbing by 0.15 m/s
// has NIS ~30 and ~8 (the shared TI recording: 33 / 25). Nothing is applied before check_min_slots.
TEST(NonHolonomic, TheCheckPassesAGroundRobotAndRefusesAHandheldRig) {
  const NonHolonomicOptions o;
  const NonHolonomicCheck early = feed(o, o.check_min_slots - 1, 0.045, 0.045);
  EXPECT_FALSE(early.active(1));
  EXPECT_EQ(early.sigma(2, 0.0), 0.0);

  const NonHolonomicCheck robot = feed(o, 300, 0.045, 0.045);
  std::cout << "ground robot: mean NIS " << robot.meanNis(1) << " / " << robot.meanNis(2) << "\n";
  EXPECT_TRUE(robot.active(1));
  EXPECT_TRUE(robot.active(2));
  EXPECT_NEAR(robot.meanNis(1), 0.7, 0.3);
  EXPECT_DOUBLE_EQ(robot.sigma(2, 0.0), o.vertical_sigma);

  const NonHolonomicCheck handheld = feed(o, 300, 0.3, 0.15);
  std::cout << "handheld: mean NIS " << handheld.meanNis(1) << " / " << handheld.meanNis(2) << "\n";
  EXPECT_FALSE(handheld.active(1));
  EXPECT_FALSE(handheld.active(2));
  EXPECT_GT(handheld.meanNis(1), 4.0 * o.check_nis);
  EXPECT_NE(handheld.note(0, 0, 0).find("that axis was off"), std::string::npos);
  EXPECT_EQ(robot.note(300, 300, 0).find("that axis was off"), std::string::npos);

  // Only the axis that moves is refused: a robot on a rough floor keeps the lateral constraint.
  const NonHolonomicCheck bumpy = feed(o, 300, 0.045, 0.2);
  EXPECT_TRUE(bumpy.active(1));
  EXPECT_FALSE(bumpy.active(2));

  NonHolonomicOptions on = o, off = o;
  on.mode = "on";
  off.mode = "off";
  EXPECT_TRUE(feed(on, 300, 0.3, 0.15).active(1));
  EXPECT_FALSE(feed(off, 300, 0.045, 0.045).active(1));
}

// In a turn the body origin may sit off the turning centre: the lateral sigma grows by
// |yaw rate| x turn_lever; the vertical one does not.
TEST(NonHolonomic, TheLateralSigmaAllowsForTheTurningCentre) {
  const NonHolonomicOptions o;
  const NonHolonomicCheck robot = feed(o, 100, 0.045, 0.045);
  EXPECT_DOUBLE_EQ(robot.sigma(1, 0.0), o.lateral_sigma);
  EXPECT_NEAR(robot.sigma(1, 1.0), std::hypot(o.lateral_sigma, o.turn_lever), 1e-12);
  EXPECT_NEAR(robot.sigma(1, -1.0), robot.sigma(1, 1.0), 1e-12);
  EXPECT_DOUBLE_EQ(robot.sigma(2, 1.0), o.vertical_sigma);
}

// Stage II 3d on a 60 s straight drive at 1 m/s with radar velocities whose sideways and vertical
// components carry 0.05 m/s of white noise (10 Hz) and a 0.01 m/s bias each: without the constraint
// the body velocity follows the radar and the path drifts sideways and up by ~0.8 m (measured 0.75 /
// 0.81 m); with it by 0.20 / 0.21 m, the bias weighted against the constraint (0.01 x 0.03^2 /
// (0.03^2 + 0.05^2) x 60 s = 0.16 m, plus the noise). A real sideways motion (0.5 m/s, a robot
// being pushed) is gated.
TEST(Stage2, TheGroundRobotConstraintHoldsTheSidewaysAndVerticalPath) {
  const auto run = [](bool constrained) {
    PoseEkf3d ekf{Stage2Options{}};
    ekf.initialize(Vec3::Zero(), Vec3(1.0, 0.0, 0.0), 0.05);
    std::mt19937 rng(11);
    std::normal_distribution<double> noise(0.0, 0.05);
    int taken = 0;
    for (int k = 1; k <= 12000; ++k) {
      ekf.propagate(Vec3::Zero(), Vec3::Zero(), Mat3::Identity(), 0.005);
      if (k % 20 != 0) continue;
      const Vec3 z(1.0 + noise(rng), 0.01 + noise(rng), 0.01 + noise(rng));
      ekf.updateBodyVelocity(z, Mat3::Identity() * 0.05 * 0.05, ekf.v_b());
      if (constrained) taken += ekf.updateNonHolonomic(0.03, 0.03, 10.83) == 3 ? 1 : 0;
    }
    return std::make_pair(ekf, taken);
  };
  const auto [with, taken] = run(true);
  const auto [without, none] = run(false);
  std::cout << "60 m straight: sideways / vertical drift without the constraint " << without.p_w().y()
            << " / " << without.p_w().z() << " m, with it " << with.p_w().y() << " / " << with.p_w().z()
            << " m\n";
  EXPECT_EQ(taken, 600);
  EXPECT_GT(std::abs(without.p_w().y()), 0.4);
  EXPECT_GT(std::abs(without.p_w().z()), 0.4);
  EXPECT_LT(std::abs(with.p_w().y()), 0.35 * std::abs(without.p_w().y()));
  EXPECT_LT(std::abs(with.p_w().z()), 0.35 * std::abs(without.p_w().z()));
  EXPECT_NEAR(with.p_w().x(), 60.0, 0.3);

  PoseEkf3d pushed{Stage2Options{}};
  pushed.initialize(Vec3::Zero(), Vec3(0.0, 0.5, 0.0), 0.01);
  EXPECT_EQ(pushed.updateNonHolonomic(0.03, 0.03, 10.83), 2);  // vertical taken, lateral gated
  EXPECT_NEAR(pushed.v_b().y(), 0.5, 1e-9);
  EXPECT_EQ(pushed.updateNonHolonomic(0.03, 0.0, 0.0), 1);  // gate off: taken; vertical sigma 0: left out
  EXPECT_LT(pushed.v_b().y(), 0.5);
}

}  // namespace
}  // namespace mrio
