// Standstill detection from the data: IMU quiet over a window and the radar not saying "moving".
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <random>

#include "mrio/core/conventions.h"
#include "mrio/estimators/common/motion_confirmation.h"
#include "mrio/estimators/common/radar_slot.h"
#include "mrio/estimators/common/standstill_detector.h"

namespace mrio {
namespace {

using Vec3 = Eigen::Vector3d;
using Verdict = StandstillDetector::RadarVerdict;

// Feeds 200 Hz IMU from `imu(t)` and a 10 Hz radar verdict from `radar(t)` over [t0, t1), and calls
// `each(t)` after every sample.
void feed(StandstillDetector& d, double t0, double t1,
          const std::function<std::pair<Vec3, Vec3>(double)>& imu,
          const std::function<Verdict(double)>& radar, const std::function<void(double)>& each = nullptr) {
  for (int k = static_cast<int>(std::lround(t0 * 200.0)); k < static_cast<int>(std::lround(t1 * 200.0));
       ++k) {
    const double t = k / 200.0;
    const auto [a, g] = imu(t);
    d.addImu(fromSeconds(t), a, g);
    if (k % 20 == 0 && radar) d.addRadar(fromSeconds(t), radar(t));
    if (each) each(t);
  }
}

// A resting IMU: gravity plus white noise of the given per-sample std, and a constant gyro bias.
std::function<std::pair<Vec3, Vec3>(double)> quietImu(double accel_std, double gyro_std, std::uint32_t seed) {
  auto rng = std::make_shared<std::mt19937>(seed);
  return [=](double) {
    std::normal_distribution<double> n01(0.0, 1.0);
    auto& r = *rng;
    const Vec3 a(0.1 + accel_std * n01(r), -0.05 + accel_std * n01(r), kGravity + accel_std * n01(r));
    const Vec3 g(0.003 + gyro_std * n01(r), -0.002 + gyro_std * n01(r), 0.001 + gyro_std * n01(r));
    return std::make_pair(a, g);
  };
}

// Quiet IMU (noise 0.02 m/s^2 and 0.002 rad/s per sample, ~1/7 and 1/10 of the thresholds) with the
// radar saying static: not judged before most of a window (0.8 * 0.4 s) of samples, static after it,
// and the static duration counts from when it became static.
TEST(Standstill, QuietImuAndStaticRadarIsStaticAfterTheWindow) {
  StandstillOptions o;
  StandstillDetector d(o);
  const auto radar = [](double) { return Verdict::kStatic; };
  feed(d, 0.0, 0.3, quietImu(0.02, 0.002, 1), radar);
  EXPECT_FALSE(d.imuQuiet()) << "judged before 0.8 of the window";
  EXPECT_FALSE(d.isStatic(fromSeconds(0.3)));
  feed(d, 0.3, 0.5, quietImu(0.02, 0.002, 2), radar);
  EXPECT_TRUE(d.imuQuiet());
  EXPECT_TRUE(d.isQuiet(fromSeconds(0.495)));
  // Not static yet: its mean specific force is judged against its own once that spans half a window.
  EXPECT_FALSE(d.isStatic(fromSeconds(0.495)));
  feed(d, 0.5, 2.0, quietImu(0.02, 0.002, 3), radar);
  EXPECT_TRUE(d.isStatic(fromSeconds(1.995)));
  // Static since ~0.32 s (the first sample with 0.8 of a window behind it).
  EXPECT_NEAR(d.staticDuration(fromSeconds(1.995)), 1.995 - 0.32, 0.02);
  // The window means: gravity and the gyro bias, to the noise averaged over ~80 samples.
  EXPECT_NEAR(d.meanAccel().z(), kGravity, 0.01);
  EXPECT_NEAR(d.meanAccel().x(), 0.1, 0.01);
  EXPECT_NEAR(d.meanGyro().x(), 0.003, 0.001);
  EXPECT_NEAR(d.meanGyro().y(), -0.002, 0.001);
  // The window holds 0.4 s of samples: 81 at 200 Hz (both ends inclusive).
  EXPECT_NEAR(d.windowSamples(), 81, 1);
}

// The radar saying nothing (TI static clutter removal: a standing robot sees no moving points) is
// no objection: the IMU alone decides.
TEST(Standstill, SilentRadarLeavesItToTheImu) {
  StandstillDetector d{StandstillOptions{}};
  feed(d, 0.0, 1.0, quietImu(0.02, 0.002, 4), nullptr);
  EXPECT_TRUE(d.isStatic(fromSeconds(0.995)));
  StandstillDetector n{StandstillOptions{}};
  feed(n, 0.0, 1.0, quietImu(0.02, 0.002, 4), [](double) { return Verdict::kNone; });
  EXPECT_TRUE(n.isStatic(fromSeconds(0.995)));
}

// Gliding smoothly (a quiet IMU) while the radar measures motion: not static. The verdict holds for
// radar_memory_s (0.35 s); after the radar falls silent for longer, the IMU decides again.
TEST(Standstill, RadarMovingIsNotStaticEvenWithAQuietImu) {
  StandstillOptions o;
  StandstillDetector d(o);
  feed(d, 0.0, 2.0, quietImu(0.02, 0.002, 5), [](double) { return Verdict::kMoving; });
  EXPECT_TRUE(d.imuQuiet());
  EXPECT_TRUE(d.radarSaysMoving(fromSeconds(1.995)));
  EXPECT_FALSE(d.isStatic(fromSeconds(1.995)));
  EXPECT_EQ(d.staticDuration(fromSeconds(1.995)), 0.0);
  // The last verdict was at 1.9 s; 0.3 s later it still holds, 0.5 s later it has expired.
  feed(d, 2.0, 2.2, quietImu(0.02, 0.002, 6), nullptr);
  EXPECT_FALSE(d.isStatic(fromSeconds(2.195)));
  feed(d, 2.2, 2.4, quietImu(0.02, 0.002, 7), nullptr);
  EXPECT_FALSE(d.radarSaysMoving(fromSeconds(2.395)));
  EXPECT_TRUE(d.isQuiet(fromSeconds(2.395)));
  feed(d, 2.4, 2.7, quietImu(0.02, 0.002, 17), nullptr);
  EXPECT_TRUE(d.isStatic(fromSeconds(2.695)));
}

// A slot the radar could not judge (kNone: a frame with too few points, a rejected solve) between
// "moving" verdicts says nothing about motion: a cruising robot with a quiet IMU stays moving. Had
// kNone replaced the verdict, one sparse frame of a single radar made it "static" (zero velocity at
// 0.5 m/s). The last "moving" still expires radar_memory_s after it was said.
TEST(Standstill, AnUnjudgedSlotDoesNotEraseARecentMoving) {
  StandstillDetector d{StandstillOptions{}};
  feed(d, 0.0, 2.0, quietImu(0.02, 0.002, 11), [](double t) {
    return std::lround(t * 10.0) % 5 == 4 ? Verdict::kNone : Verdict::kMoving;  // every 5th unjudged
  });
  EXPECT_TRUE(d.imuQuiet());
  EXPECT_FALSE(d.isStatic(fromSeconds(1.995)));
  EXPECT_EQ(d.staticDuration(fromSeconds(1.995)), 0.0) << "static at some unjudged slot";
  // Then unjudged only: moving holds 0.35 s past the last "moving" (1.8 s), then the IMU decides.
  feed(d, 2.0, 2.1, quietImu(0.02, 0.002, 12), [](double) { return Verdict::kNone; });
  EXPECT_FALSE(d.isStatic(fromSeconds(2.095)));
  feed(d, 2.1, 2.3, quietImu(0.02, 0.002, 13), [](double) { return Verdict::kNone; });
  EXPECT_TRUE(d.isQuiet(fromSeconds(2.295)));
  // A static verdict is not kept alive the same way: it is no objection to begin with.
  StandstillDetector s{StandstillOptions{}};
  feed(s, 0.0, 1.0, quietImu(0.02, 0.002, 14), [](double) { return Verdict::kStatic; });
  feed(s, 1.0, 1.5, quietImu(0.5, 0.05, 15), [](double) { return Verdict::kNone; });
  EXPECT_FALSE(s.isStatic(fromSeconds(1.495)));
}

// Vibration: a running engine or a rough floor. Sinusoids of amplitude A have std A / sqrt(2); at
// 1.4x the thresholds (accel 0.15 m/s^2, gyro 0.02 rad/s) the IMU is not quiet, at 0.7x it is, so the
// thresholds are pinned to within a factor 2 and on the right axis (the per-axis max).
TEST(Standstill, VibratingImuIsNotStatic) {
  const StandstillOptions o;
  auto vibrating = [&](double accel_factor, double gyro_factor, int axis) {
    return [=](double t) {
      Vec3 a(0.0, 0.0, kGravity), g = Vec3::Zero();
      const double s = std::sqrt(2.0) * std::sin(2.0 * M_PI * 23.0 * t);
      a(axis) += accel_factor * o.accel_std_max * s;
      g(axis) += gyro_factor * o.gyro_std_max * s;
      return std::make_pair(a, g);
    };
  };
  const auto radar = [](double) { return Verdict::kStatic; };
  for (int axis = 0; axis < 3; ++axis) {
    StandstillDetector shaking_accel(o), shaking_gyro(o), humming(o);
    feed(shaking_accel, 0.0, 2.0, vibrating(1.4, 0.0, axis), radar);
    feed(shaking_gyro, 0.0, 2.0, vibrating(0.0, 1.4, axis), radar);
    feed(humming, 0.0, 2.0, vibrating(0.7, 0.7, axis), radar);
    EXPECT_FALSE(shaking_accel.isStatic(fromSeconds(1.995))) << "axis " << axis;
    EXPECT_FALSE(shaking_gyro.isStatic(fromSeconds(1.995))) << "axis " << axis;
    EXPECT_TRUE(humming.isStatic(fromSeconds(1.995))) << "axis " << axis;
  }
}

// A standstill interrupted by motion restarts its duration.
TEST(Standstill, DurationRestartsAfterMotion) {
  StandstillDetector d{StandstillOptions{}};
  const auto stat = [](double) { return Verdict::kStatic; };
  feed(d, 0.0, 1.0, quietImu(0.02, 0.002, 8), stat);
  EXPECT_GT(d.staticDuration(fromSeconds(0.995)), 0.6);
  feed(d, 1.0, 1.5, quietImu(0.5, 0.05, 9), [](double) { return Verdict::kMoving; });
  EXPECT_EQ(d.staticDuration(fromSeconds(1.495)), 0.0);
  feed(d, 1.5, 3.0, quietImu(0.02, 0.002, 10), stat);
  // Static again once the noisy samples have left the window (~1.9 s).
  EXPECT_NEAR(d.staticDuration(fromSeconds(2.995)), 2.995 - 1.9, 0.05);
}

// A robot creeping off: its acceleration rises smoothly to 0.1 m/s^2 over a second (a C2 ramp, as a
// drive's speed controller starts), too gently for the std test, while static clutter removal leaves
// the radar blind below a few cm/s (no verdict; the simulated rig sees the walls from ~0.07 m/s, 1.2 s
// in). The specific force leaving the standstill's own mean by 0.04 m/s^2 ends the standstill 0.66 s
// after the onset (measured), at 0.018 m/s, and the end holds through a steady acceleration that the
// std test and a fresh mean would both pass. Without the test (accel_shift_max 0) the detector stays
// static, and a filter holds zero velocity until the radar sees the robot: ~4 cm lost.
TEST(Standstill, ACreepingStartEndsTheStandstillBeforeTheRadarSeesIt) {
  const auto creep = [](double onset) {
    auto quiet = quietImu(0.014, 0.0014, 21);  // the Pixhawk's per-sample noise at 200 Hz
    return [=](double t) {
      auto [a, g] = quiet(t);
      const double x = std::clamp(t - onset, 0.0, 1.0);
      a.x() += 0.1 * x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
      return std::make_pair(a, g);
    };
  };
  const auto speed = [](double t_since_onset) {  // of the ramp above, integrated
    const double x = std::clamp(t_since_onset, 0.0, 1.0);
    return 0.1 * x * x * x * x * (2.5 + x * (-3.0 + x)) + 0.1 * std::max(0.0, t_since_onset - 1.0);
  };
  const auto none = [](double) { return Verdict::kNone; };
  StandstillOptions o;
  StandstillDetector d(o);
  const double onset = 3.0;
  double t_end = -1.0, first_static_at_rest_missing = -1.0, first_static_while_held = -1.0;
  feed(d, 0.0, 6.0, creep(onset), none, [&](double t) {
    const bool st = d.isStatic(fromSeconds(t));
    if (t > 2.0 && t < onset && !st && first_static_at_rest_missing < 0.0) first_static_at_rest_missing = t;
    if (t > onset && t_end < 0.0 && !st) t_end = t;
    if (t_end > 0.0 && t < t_end + o.accel_shift_hold_s - 0.01 && st && first_static_while_held < 0.0)
      first_static_while_held = t;
  });
  EXPECT_LT(first_static_at_rest_missing, 0.0) << "not static at rest, t=" << first_static_at_rest_missing;
  EXPECT_LT(first_static_while_held, 0.0) << "static while held, t=" << first_static_while_held;
  StandstillOptions off = o;
  off.accel_shift_max = 0.0;
  StandstillDetector blind(off);
  feed(blind, 0.0, 6.0, creep(onset), none);  // the same samples: creep() reseeds its noise
  ASSERT_GT(t_end, onset);
  std::cout << "standstill ended " << t_end - onset << " s after the onset, at " << speed(t_end - onset)
            << " m/s\n";
  EXPECT_LT(t_end - onset, 0.8);
  EXPECT_LT(speed(t_end - onset), 0.025);
  EXPECT_TRUE(blind.isStatic(fromSeconds(5.995))) << "the std test alone sees no creep";
}

// Rolling to a stop: the radar said "moving" until 1.5 s and then nothing (blind below a few cm/s),
// and the deceleration fades out over 1.5 s, until 3 s. The detector is quiet once the verdict has
// expired (the gyro may calibrate from then on), static 0.2 s later at the earliest, once its mean
// specific force has been judged; a deceleration fading this slowly passes that test at 2.05 s
// (measured: 0.07 m/s^2, 0.03 m/s left), and its further change re-judges it, but never ends the
// standstill as a start would: the radar saw motion less than 3 s before.
TEST(Standstill, ARobotRollingToAStopStaysQuiet) {
  auto quiet = quietImu(0.014, 0.0014, 22);
  const double t_stop = 3.0;  // the deceleration ends here
  const auto imu = [&](double t) {
    auto [a, g] = quiet(t);
    const double x = std::clamp((t_stop - t) / 1.5, 0.0, 1.0);  // 1 -> 0 over the last 1.5 s
    a.x() -= 0.1 * x * x * (3.0 - 2.0 * x);
    return std::make_pair(a, g);
  };
  StandstillDetector d{StandstillOptions{}};
  double first_quiet = -1.0, first_static = -1.0;
  feed(
      d, 0.0, 5.0, imu, [](double t) { return t < 1.6 ? Verdict::kMoving : Verdict::kNone; },
      [&](double t) {
        if (first_quiet < 0.0 && d.isQuiet(fromSeconds(t))) first_quiet = t;
        if (first_static < 0.0 && d.isStatic(fromSeconds(t))) first_static = t;
      });
  std::cout << "quiet from " << first_quiet << " s, static from " << first_static << " s (stop at " << t_stop
            << " s)\n";
  ASSERT_GT(first_quiet, 0.0);
  ASSERT_GT(first_static, 0.0);
  EXPECT_NEAR(first_quiet, 1.5 + 0.35, 0.1) << "when the moving verdict expires";
  EXPECT_GE(first_static, first_quiet + 0.19) << "static before its specific force was judged";
  EXPECT_NEAR(d.staticDuration(fromSeconds(4.995)), 4.995 - first_quiet, 0.01) << "quiet since";
  EXPECT_TRUE(d.isStatic(fromSeconds(4.995)));
}

// A rig tilted slowly by hand at rest (0.6 deg over 4 s, under max_rate): the specific force turns
// with it, by g sin(0.6 deg) = 0.10 m/s^2, 2.5 times accel_shift_max; measured in a frame the gyro
// holds fixed it does not move, and the rig stays static.
TEST(Standstill, ASlowlyTiltedRigStaysStatic) {
  const Vec3 b_g(0.003, -0.002, 0.001);
  auto quiet = quietImu(0.014, 0.0014, 23);
  const auto angle = [](double t) {
    const double x = std::clamp((t - 2.0) / 4.0, 0.0, 1.0);
    return 0.6 * kRadPerDeg * x * x * (3.0 - 2.0 * x);
  };
  const auto imu = [&](double t) {
    auto [a, g] = quiet(t);
    const double th = angle(t), rate = (angle(t + 1e-4) - angle(t - 1e-4)) / 2e-4;
    const Vec3 f(0.1, -0.05 + kGravity * std::sin(th), kGravity * std::cos(th));  // R_x(th)^T g (+ offsets)
    return std::make_pair(Vec3(a - Vec3(0.1, -0.05, kGravity) + f), Vec3(g + Vec3(rate, 0.0, 0.0)));
  };
  StandstillDetector d{StandstillOptions{}};
  d.setGyroBias(b_g, true);
  double first_not_static = -1.0;
  feed(
      d, 0.0, 7.0, imu, [](double) { return Verdict::kNone; },
      [&](double t) {
        if (t > 1.0 && first_not_static < 0.0 && !d.isStatic(fromSeconds(t))) first_not_static = t;
      });
  EXPECT_LT(first_not_static, 0.0) << "not static at t=" << first_not_static;
}

TEST(Standstill, OptionsValidation) {
  EXPECT_EQ(StandstillOptions{}.validate(), "");
  StandstillOptions o;
  o.window_s = 0.0;
  EXPECT_NE(o.validate().find("window_s"), std::string::npos);
  o = {};
  o.moving_speed = -1.0;
  EXPECT_NE(o.validate().find("moving_speed"), std::string::npos);
  o = {};
  o.static_speed = 0.1;  // above moving_speed
  EXPECT_NE(o.validate().find("static_speed"), std::string::npos);
  o = {};
  o.accel_shift_max = -0.01;
  EXPECT_NE(o.validate().find("accel_shift_max"), std::string::npos);
}

}  // namespace
}  // namespace mrio

namespace mrio {
namespace {

RadarScan scanAt(double t, int radar) {
  RadarScan s;
  s.t = fromSeconds(t);
  s.radar_id = radar;
  return s;
}

// Two radars at 10 Hz, then silence from 1.0 s. Nothing is filled before 3 periods of silence
// (1.3 s); from then on one empty scan per radar per period, at the current time, each set once. A
// dropped frame (a 0.3 s interval) must not stretch the measured period.
TEST(MissingScanFiller, FillsOneSetPerPeriodOnceTheRadarsHaveBeenSilentLongEnough) {
  MissingScanFiller filler(3.0, 2);
  EXPECT_TRUE(filler.due(fromSeconds(5.0)).empty());  // no period measured yet
  for (int k = 0; k <= 10; ++k) {
    if (k == 4 || k == 5) continue;  // radar 0 drops two frames
    filler.onScan(scanAt(0.1 * k, 0));
  }
  for (int k = 0; k <= 10; ++k) filler.onScan(scanAt(0.1 * k + 0.003, 1));
  EXPECT_NEAR(filler.periodSeconds(), 0.1, 1e-6);
  EXPECT_TRUE(filler.due(fromSeconds(1.25)).empty());
  const std::vector<RadarScan> first = filler.due(fromSeconds(1.31));
  ASSERT_EQ(first.size(), 2u);  // one set, not the backdated 1.103 and 1.203 ones
  EXPECT_EQ(first[0].radar_id, 0);
  EXPECT_EQ(first[1].radar_id, 1);
  EXPECT_NEAR(toSeconds(first[0].t), 1.31, 1e-9);
  EXPECT_TRUE(first[0].points.empty());
  EXPECT_TRUE(filler.due(fromSeconds(1.35)).empty());  // the 1.31 set is not repeated
  EXPECT_EQ(filler.due(fromSeconds(1.41)).size(), 2u);
  // A real scan ends it: silence must last 3 periods again. Its 0.5 s interval now counts as a frame
  // interval (up to 1 s does), so the 90 % quantile of the 19 intervals is the 0.3 s one.
  filler.onScan(scanAt(1.5, 0));
  const double period = filler.periodSeconds();
  EXPECT_NEAR(period, 0.3, 1e-6);
  EXPECT_TRUE(filler.due(fromSeconds(1.5 + 3.0 * period - 0.01)).empty());
  EXPECT_EQ(filler.due(fromSeconds(1.5 + 3.0 * period + 0.01)).size(), 2u);
  // A long silence (a paused recording) yields one set, not one per missed period.
  EXPECT_EQ(filler.due(fromSeconds(600.0)).size(), 2u);
  // skipTo: nothing for the time skipped (an IMU gap), then one per period again.
  filler.skipTo(fromSeconds(700.0));
  EXPECT_TRUE(filler.due(fromSeconds(700.0 + period - 0.01)).empty());
  EXPECT_EQ(filler.due(fromSeconds(700.0 + period + 0.01)).size(), 2u);
}

// A burst at start-up (three scans 5 ms apart) must not set a 5 ms period for good: the period is a
// high quantile of recent intervals, so ten 10 Hz frames later it is 0.1 s and 0.2 s of silence is
// nothing yet.
TEST(MissingScanFiller, AStartupBurstDoesNotShrinkThePeriod) {
  MissingScanFiller filler(3.0, 1);
  for (double t : {0.0, 0.005, 0.010}) filler.onScan(scanAt(t, 0));
  EXPECT_NEAR(filler.periodSeconds(), 0.005, 1e-9);
  for (int k = 1; k <= 10; ++k) filler.onScan(scanAt(0.010 + 0.1 * k, 0));
  EXPECT_NEAR(filler.periodSeconds(), 0.1, 1e-6);
  EXPECT_TRUE(filler.due(fromSeconds(1.21)).empty());
  EXPECT_EQ(filler.due(fromSeconds(1.32)).size(), 1u);
}

TEST(MissingScanFiller, OffWhenAfterPeriodsIsNotPositive) {
  MissingScanFiller filler(0.0, 1);
  for (int k = 0; k < 5; ++k) filler.onScan(scanAt(0.1 * k, 0));
  EXPECT_TRUE(filler.due(fromSeconds(10.0)).empty());
}

// Two solutions 0.1 s apart confirm motion when they agree to within their covariances and 1 m/s^2
// of change; a lone ghost reading, a disagreeing pair, a pair too far apart in time or one broken
// by a non-moving solve does not.
TEST(MotionConfirmation, TakesTwoAgreeingSolutions) {
  const Eigen::Matrix3d cov = Eigen::Matrix3d::Identity() * 0.05 * 0.05;
  const Timestamp t0 = fromSeconds(10.0);
  MotionConfirmation c;
  EXPECT_FALSE(c.confirm(t0, Vec3(0.5, 0.0, 0.0), cov));
  EXPECT_TRUE(c.confirm(t0 + fromSeconds(0.1), Vec3(0.55, 0.02, 0.0), cov));
  EXPECT_TRUE(c.confirm(t0 + fromSeconds(0.2), Vec3(0.55, 0.0, 0.0), cov));  // driving on
  EXPECT_FALSE(c.confirm(t0 + fromSeconds(0.3), Vec3(5.0, 0.0, 0.0), cov));  // a ghost
  EXPECT_FALSE(c.confirm(t0 + fromSeconds(0.4), Vec3(0.5, 0.0, 0.0), cov));  // judged against the ghost
  EXPECT_TRUE(c.confirm(t0 + fromSeconds(0.5), Vec3(0.5, 0.0, 0.0), cov));
  EXPECT_FALSE(c.confirm(t0 + fromSeconds(1.0), Vec3(0.5, 0.0, 0.0), cov));  // 0.5 s later: too late
  c.reset();
  EXPECT_FALSE(c.confirm(t0 + fromSeconds(1.1), Vec3(0.5, 0.0, 0.0), cov));  // reset: nothing to agree with
  // 0.7 m/s apart: chi-square 0.49 / (2 x 0.05^2 + 0.1^2) = 33 > 16.27.
  EXPECT_FALSE(c.confirm(t0 + fromSeconds(1.2), Vec3(1.2, 0.0, 0.0), cov));
  // 0.3 m/s apart is within 1 m/s^2 of change over 0.1 s and the covariances: chi-square 6.
  EXPECT_TRUE(c.confirm(t0 + fromSeconds(1.3), Vec3(0.9, 0.0, 0.0), cov));
}

}  // namespace
}  // namespace mrio
