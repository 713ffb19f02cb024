// mrio-ekf end to end on a synthetic ground-robot run created through the factory: 3 s standstill,
// then a 5 m circle at 0.5 m/s for 60 s; IMU at 200 Hz with accelerometer and gyro biases (mounted
// rotated, off the body origin), four lever-armed radars seeing static scatterers with Doppler from
// the truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/estimators/factory/factory.h"
#include "mrio/estimators/mrio_ekf/mrio_ekf.h"

namespace mrio {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

RadarExtrinsic radar(const std::string& name, double pitch, double yaw, const Vec3& p) {
  RadarExtrinsic r;
  r.name = name;
  r.T_br.q = Eigen::Quaterniond(rotationFromRpy(0.0, pitch, yaw));
  r.T_br.p = p;
  return r;
}

// Integral of the smoothstep 3x^2 - 2x^3 from 0 to x (x clamped below at 0, linear beyond 1).
double smoothstepIntegral(double x) {
  if (x <= 0.0) return 0.0;
  if (x < 1.0) return x * x * x - 0.5 * x * x * x * x;
  return 0.5 + (x - 1.0);
}
double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}
double smoothstepRate(double x) { return x > 0.0 && x < 1.0 ? 6.0 * x * (1.0 - x) : 0.0; }

// Planar ground-robot motion, analytic: forward speed u, yaw rate r, level floor.
struct Motion {
  virtual ~Motion() = default;
  virtual double duration() const = 0;
  virtual double u(double t) const = 0;
  virtual double du(double t) const = 0;
  virtual double r(double t) const = 0;
  virtual double dr(double t) const = 0;
  virtual double yaw(double t) const = 0;
  virtual Vec3 position(double t) const = 0;
  Mat3 R_wb(double t) const { return rotationFromRpy(0.0, 0.0, yaw(t)); }
  Vec3 vBody(double t) const { return {u(t), 0.0, 0.0}; }
  Vec3 omega(double t) const { return {0.0, 0.0, r(t)}; }
  Vec3 omegaDot(double t) const { return {0.0, 0.0, dr(t)}; }
  Vec3 specificForce(double t) const { return {du(t), r(t) * u(t), kGravity}; }
};

// At rest at the origin facing +x until t_static, then a C1 ramp to `speed` over `ramp` seconds,
// all the while on a left-hand circle of radius `radius` (yaw rate u / radius).
struct CircleRun : Motion {
  double t_static = 3.0;
  double ramp = 1.0;  // peak acceleration 1.5 * speed / ramp = 0.75 m/s^2
  double speed = 0.5;
  double radius = 5.0;
  double end = 63.0;

  double duration() const override { return end; }
  double u(double t) const override { return speed * smoothstep((t - t_static) / ramp); }
  double du(double t) const override { return speed * smoothstepRate((t - t_static) / ramp) / ramp; }
  double r(double t) const override { return u(t) / radius; }
  double dr(double t) const override { return du(t) / radius; }
  double arc(double t) const { return speed * ramp * smoothstepIntegral((t - t_static) / ramp); }
  double yaw(double t) const override { return arc(t) / radius; }
  Vec3 position(double t) const override {
    const double a = yaw(t);
    return {radius * std::sin(a), radius * (1.0 - std::cos(a)), 0.0};
  }
};

// A skid-steer robot turning on the spot: at rest, then yaw rate `rate` from t_start to t_stop (1 s
// C1 ramps), then at rest again. The body origin does not move.
struct SpinRun : Motion {
  double t_start = 3.0, t_stop = 13.0, rate = 0.3, end = 16.0;
  double duration() const override { return end; }
  double u(double) const override { return 0.0; }
  double du(double) const override { return 0.0; }
  double r(double t) const override { return rate * (smoothstep(t - t_start) - smoothstep(t - t_stop)); }
  double dr(double t) const override {
    return rate * (smoothstepRate(t - t_start) - smoothstepRate(t - t_stop));
  }
  double yaw(double t) const override {
    return rate * (smoothstepIntegral(t - t_start) - smoothstepIntegral(t - t_stop));
  }
  Vec3 position(double) const override { return Vec3::Zero(); }
};

// Straight ahead along +x with a stop: at rest until t_go, 0.5 m/s, rolling to a stop over 1 s from
// t_stop, at rest for `hold` seconds, then on again (1 s C1 ramps throughout).
struct StopAndGoRun : Motion {
  double t_go = 3.0, t_stop = 10.0, hold = 4.0, speed = 0.5, end = 20.0;
  double duration() const override { return end; }
  double u(double t) const override {
    return speed * (smoothstep(t - t_go) - smoothstep(t - t_stop) + smoothstep(t - t_stop - 1.0 - hold));
  }
  double du(double t) const override {
    return speed *
           (smoothstepRate(t - t_go) - smoothstepRate(t - t_stop) + smoothstepRate(t - t_stop - 1.0 - hold));
  }
  double r(double) const override { return 0.0; }
  double dr(double) const override { return 0.0; }
  double yaw(double) const override { return 0.0; }
  Vec3 position(double t) const override {
    return {speed * (smoothstepIntegral(t - t_go) - smoothstepIntegral(t - t_stop) +
                     smoothstepIntegral(t - t_stop - 1.0 - hold)),
            0.0, 0.0};
  }
};

struct SimOptions {
  Pose3 T_bi;                                     ///< IMU mounting
  Vec3 accel_bias_i = Vec3(0.15, -0.10, 0.08);    ///< [m/s^2] IMU frame
  Vec3 gyro_bias_i = Vec3(0.003, -0.002, 0.004);  ///< [rad/s] IMU frame (0.23 deg/s on z)
  double accel_noise = 0.004;   ///< [m/s^2/sqrt(Hz)] -> 0.057 m/s^2 per sample, under accel_std_max
  double gyro_noise = 2e-4;     ///< [rad/s/sqrt(Hz)]
  double doppler_sigma = 0.02;  ///< [m/s]
  /// [m/s] static clutter removal: points with |Doppler| below this are not reported (0: off)
  double clutter_gate = 0.0;
  double blind_from = -1.0, blind_to = -1.0;  ///< [s] the radars report empty scans in between
  /// [s] the slot starting here reports the Doppler of ghost_v_b (a ghost-dominated frame; < 0: none)
  double ghost_at = -1.0;
  Vec3 ghost_v_b = Vec3(-1.6, 0.0, 0.0);
  /// [s] from ghosts_from until ghosts_until every scan also holds 4 ghost / person points with
  /// random Doppler (+-2 m/s)
  double ghosts_from = -1e9, ghosts_until = -1.0;
  /// [s] from person_from until person_until radar person_radar also holds 5 points of a person
  /// walking past and its mirror images, whose Doppler reads as if the body moved at person_v_b
  /// (-1: none)
  int person_radar = -1;
  double person_from = -1.0, person_until = -1.0;
  Vec3 person_v_b = Vec3(-0.6, 0.1, 0.0);
  bool publish_empty_scans = true;  ///< false: a scan with no point is not published at all
  /// every Nth frame of each radar keeps only its first 2 points, too few to solve (0: none)
  int sparse_every = 0;
  double landmarks_x_max = 12.0;  ///< [m] the scatterers' extent ahead along +x
  /// Every IMU sample reports this orientation q_wi (a driver's constant; unset: none reported)
  std::optional<Eigen::Quaterniond> reported_q_wi;
  std::uint32_t seed = 5;
};

Rig fourRadarRig(const Pose3& T_bi) {
  Rig rig;
  rig.T_bi = T_bi;
  rig.radars.push_back(radar("front", 0.0, 0.0, {0.30, 0.00, 0.15}));
  rig.radars.push_back(radar("left", 0.0, 90.0 * kRadPerDeg, {0.20, 0.22, 0.12}));
  rig.radars.push_back(radar("rear", 0.0, 180.0 * kRadPerDeg, {-0.25, 0.00, 0.20}));
  rig.radars.push_back(radar("right_up", -20.0 * kRadPerDeg, -90.0 * kRadPerDeg, {0.20, -0.22, 0.20}));
  return rig;
}

struct Event {
  Timestamp t;
  bool is_imu;
  ImuSample imu;
  RadarScan scan;
};

// All inputs in measurement-time order. The radars fire at 10 Hz, 3 ms apart (one slot).
std::vector<Event> simulate(const Motion& run, const Rig& rig, const SimOptions& so) {
  std::mt19937 rng(so.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto noise3 = [&](double s) { return Vec3(s * n01(rng), s * n01(rng), s * n01(rng)); };
  // Static scatterers around the circle (walls, pillars): centre (0, 5), out to ~12 m.
  std::uniform_real_distribution<double> ux(-12.0, so.landmarks_x_max), uy(-7.0, 17.0), uz(-0.3, 2.0);
  std::vector<Vec3> landmarks;
  for (int i = 0; i < 800; ++i) landmarks.emplace_back(ux(rng), uy(rng), uz(rng));

  std::vector<Event> events;
  const Timestamp t0 = fromSeconds(1000.0);  // an arbitrary epoch
  const Mat3 R_bi = rig.T_bi.R();
  const double dt = 0.005;
  for (int k = 0; k * dt <= run.duration(); ++k) {
    const double t = k * dt;
    const Vec3 w = run.omega(t);
    // Specific force at the IMU's position: plus tangential and centripetal lever-arm terms.
    const Vec3 f_imu_b =
        run.specificForce(t) + run.omegaDot(t).cross(rig.T_bi.p) + w.cross(w.cross(rig.T_bi.p));
    Event e{t0 + fromSeconds(t), true, {}, {}};
    e.imu.t = e.t;
    e.imu.accel_i = R_bi.transpose() * f_imu_b + so.accel_bias_i + noise3(so.accel_noise / std::sqrt(dt));
    e.imu.gyro_i = R_bi.transpose() * w + so.gyro_bias_i + noise3(so.gyro_noise / std::sqrt(dt));
    if (so.reported_q_wi) {
      e.imu.has_orientation = true;
      e.imu.q_wi = *so.reported_q_wi;
    }
    events.push_back(e);
  }
  for (int k = 0; 0.1 * k + 0.05 <= run.duration(); ++k) {
    for (std::size_t j = 0; j < rig.radars.size(); ++j) {
      const double t = 0.1 * k + 0.05 + 0.003 * static_cast<double>(j);
      const RadarExtrinsic& r = rig.radars[j];
      const Mat3 R_wr = run.R_wb(t) * r.T_br.R();
      const Vec3 p_wr = run.position(t) + run.R_wb(t) * r.T_br.p;
      const bool ghost = so.ghost_at >= 0.0 && t >= so.ghost_at && t < so.ghost_at + 0.1;
      const Vec3 v_r =
          r.T_br.R().transpose() * ((ghost ? so.ghost_v_b : run.vBody(t)) + run.omega(t).cross(r.T_br.p));
      Event e{t0 + fromSeconds(t), false, {}, {}};
      e.scan.t = e.t;
      e.scan.radar_id = static_cast<int>(j);
      const bool blind = t >= so.blind_from && t < so.blind_to;
      for (const Vec3& l : landmarks) {
        if (blind) break;
        const Vec3 p_r = R_wr.transpose() * (l - p_wr);
        const double range = p_r.norm();
        if (range < 0.5 || range > 9.5) continue;
        if (std::abs(std::atan2(p_r.y(), p_r.x())) > 60.0 * kRadPerDeg) continue;
        if (std::abs(std::asin(p_r.z() / range)) > 20.0 * kRadPerDeg) continue;
        RadarPoint p;
        p.p_r = p_r;
        p.doppler = -(p_r / range).dot(v_r) + so.doppler_sigma * n01(rng);
        if (std::abs(p.doppler) < so.clutter_gate) continue;
        p.intensity = 20.0;
        e.scan.points.push_back(p);
      }
      std::uniform_real_distribution<double> u(-1.0, 1.0);
      for (int g = 0; t >= so.ghosts_from && t < so.ghosts_until && g < 4; ++g) {
        RadarPoint p;
        p.p_r = Vec3(3.0 + 2.0 * u(rng), 2.0 * u(rng), 0.5 * u(rng));
        p.doppler = 2.0 * u(rng);
        p.intensity = 20.0;
        e.scan.points.push_back(p);
      }
      if (static_cast<int>(j) == so.person_radar && t >= so.person_from && t < so.person_until) {
        const Vec3 v_person_r = r.T_br.R().transpose() * so.person_v_b;
        for (int g = 0; g < 5; ++g) {  // spread over the field of view, as its mirror images on the walls
          RadarPoint p;
          const double az = (-40.0 + 20.0 * g) * kRadPerDeg, el = (g % 2 ? 12.0 : -8.0) * kRadPerDeg;
          p.p_r = 3.0 * Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
          p.doppler = -(p.p_r.normalized()).dot(v_person_r) + so.doppler_sigma * n01(rng);
          p.intensity = 20.0;
          e.scan.points.push_back(p);
        }
      }
      if (so.sparse_every > 0 && k % so.sparse_every == so.sparse_every - 1 && e.scan.points.size() > 2)
        e.scan.points.resize(2);
      if (e.scan.points.empty() && !so.publish_empty_scans) continue;
      events.push_back(e);
    }
  }
  std::stable_sort(events.begin(), events.end(), [](const Event& a, const Event& b) { return a.t < b.t; });
  return events;
}

struct RunResult {
  std::vector<EstimatorOutput> outputs;
  std::vector<std::string> notes;
  RunStats stats;
  double final_error_2d = 0.0;
  double max_error_2d = 0.0;
  double final_error_z = 0.0;
  double max_static_speed = 0.0;  ///< over outputs before the robot moves
  double init_time_s = -1.0;      ///< since the start of the data
};

const MrioEkfOptions& defaultMrioEkfOptions() {
  static const MrioEkfOptions o;
  return o;
}

/// Feeds the simulated events to the estimator in time order, then finishes it.
void play(Estimator& est, const std::vector<Event>& events) {
  for (const Event& e : events) {
    if (e.is_imu) {
      est.addImu(e.imu);
    } else {
      est.addRadarScan(e.scan);
    }
  }
  est.finish();
}

RunResult runSettings(const std::string& estimator, const EstimatorSettings& settings, const Motion& run,
                      const SimOptions& so, const Rig& rig, double t_moving = 3.0) {
  std::unique_ptr<Estimator> est = createEstimator(estimator, settings, rig);
  EXPECT_EQ(est->name(), estimator);
  RunResult res;
  play(*est, simulate(run, rig, so));
  res.outputs = est->takeOutputs();
  res.notes = est->notes();
  res.stats = est->stats();
  const Timestamp t0 = fromSeconds(1000.0);
  for (const EstimatorOutput& o : res.outputs) {
    const double t = toSeconds(o.state.t - t0);
    const Vec3 d = o.state.p_wb - run.position(t);
    res.max_error_2d = std::max(res.max_error_2d, d.head<2>().norm());
    if (t < t_moving) res.max_static_speed = std::max(res.max_static_speed, o.state.v_w.norm());
  }
  if (!res.outputs.empty()) {
    const NavState& last = res.outputs.back().state;
    const Vec3 d = last.p_wb - run.position(toSeconds(last.t - t0));
    res.final_error_2d = d.head<2>().norm();
    res.final_error_z = std::abs(d.z());
  }
  if (res.stats.counter("init/time_ns") != 0)
    res.init_time_s = toSeconds(res.stats.counter("init/time_ns") - t0);
  return res;
}

RunResult runEstimator(const std::string& mode, const Motion& run, const SimOptions& so, const Rig& rig,
                       double t_moving = 3.0, const MrioEkfOptions& options = defaultMrioEkfOptions(),
                       const std::string& estimator = "mrio-ekf") {
  EstimatorSettings settings;
  settings.mrio_ekf = options;
  settings.mrio_ekf.stage2.mode = mode;
  return runSettings(estimator, settings, run, so, rig, t_moving);
}

struct Case {
  std::string mode;
  bool rotated_imu;
};
void PrintTo(const Case& c, std::ostream* os) {
  *os << "mode " << c.mode << (c.rotated_imu ? ", IMU upside down" : "");
}

class MrioEkfCircle : public ::testing::TestWithParam<Case> {};

struct CircleChecks {
  double max_final_2d = 0.1;
  double max_gyro_bias_z_error = 3e-4;
};

void checkCircleRun(const Case& c, const CircleRun& run, const CircleChecks& checks) {
  SimOptions so;
  if (c.rotated_imu) {
    // A flight controller upside down (180 deg about x), 0.1 m ahead of the body origin.
    so.T_bi.q = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Vec3::UnitX()));
    so.T_bi.p = Vec3(0.1, 0.02, 0.05);
  }
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult r = runEstimator(c.mode, run, so, rig, run.t_static);
  std::cout << "mode " << c.mode << (c.rotated_imu ? ", IMU upside down" : "") << ", start ramp " << run.ramp
            << " s: " << r.outputs.size() << " outputs, initialised at " << r.init_time_s
            << " s, final 2D error " << r.final_error_2d << " m (max " << r.max_error_2d
            << "), final z error " << r.final_error_z << " m\n";
  for (const std::string& n : r.notes) std::cout << "  note: " << n << "\n";
  ASSERT_FALSE(r.outputs.empty());
  // Initialised on the standstill found in the data, well before the robot drives off at 3 s (no
  // fixed 10 s static period): the detector needs 0.8 of its 0.4 s window plus init_static_s = 0.5 s.
  ASSERT_FALSE(r.notes.empty());
  EXPECT_NE(r.notes.front().find("standstill detected in the data"), std::string::npos) << r.notes.front();
  EXPECT_GT(r.init_time_s, 0.5);
  EXPECT_LT(r.init_time_s, 1.5);
  EXPECT_GT(r.stats.counter("standstill/updates"), 10);
  EXPECT_GT(r.stats.counter("stage1/velocity_updates"), 500);  // ~600 moving slots
  EXPECT_LT(r.stats.counter("stage1/velocity_gated"), 10);
  // Standing still: the speed stays at the zero-velocity-update level.
  EXPECT_LT(r.max_static_speed, 0.02);
  EXPECT_LT(r.final_error_2d, checks.max_final_2d);
  EXPECT_LT(r.max_error_2d, 1.5 * checks.max_final_2d);
  // Height on a level floor: the initial tilt error b_xy / g = 0.018 rad (the offset is unobservable
  // at rest) is only told apart from the offset once the robot has turned, so the first ~5-8 m climb
  // or sink by up to 0.15 m; measured 0.06-0.14 m. 0.2 m; a gravity-removal error would be metres.
  EXPECT_LT(r.final_error_z, 0.2);
  // The biases, in the body frame: the gyro z bias from the standstill, the accelerometer offset from
  // the driving (0.03 m/s^2: Stage I's convergence on 60 s with turns, see test_stage1).
  const NavState& last = r.outputs.back().state;
  const Vec3 gyro_bias_b = so.T_bi.R() * so.gyro_bias_i, accel_bias_b = so.T_bi.R() * so.accel_bias_i;
  std::cout << "  gyro bias " << last.gyro_bias.transpose() << " (truth " << gyro_bias_b.transpose()
            << "), accel bias " << last.accel_bias.transpose() << " (truth " << accel_bias_b.transpose()
            << ")\n";
  EXPECT_NEAR(last.gyro_bias.z(), gyro_bias_b.z(), checks.max_gyro_bias_z_error);
  EXPECT_LT((last.accel_bias - accel_bias_b).cwiseAbs().maxCoeff(), 0.03);
  // The radar velocity of the last slot is the truth to the ego-velocity noise.
  EXPECT_TRUE(last.has_radar_velocity);
  EXPECT_LT((last.radar_velocity_b - run.vBody(toSeconds(last.t) - 1000.0)).norm(), 0.03);
  EXPECT_FALSE(r.outputs.back().inliers_b.empty());
}

// Error budget (measured figures printed): the gyro z bias is calibrated during the ~2.2 s of
// standstill after initialisation from 200 Hz samples of 2e-4 rad/s/sqrt(Hz) white noise, leaving
// ~1.4e-4 rad/s (1 sigma; measured 5e-5, so the 3e-4 bound is ~2 sigma); over 60 s that turns the
// heading by < 0.01 rad, i.e. < ~0.05 m on a 5 m circle; the radar velocity (~0.005 m/s per slot)
// adds ~1 cm of random walk. Measured final 2D errors: 0.011 m (3d), 0.006 m (2d), 0.018 m (3d, IMU
// upside down). The bound 0.1 m is ~2x the 1-sigma budget. For scale: with the gyro bias left
// uncalibrated (measured on this circle with the IMU noise raised above accel_std_max, so no
// standstill was found and it initialised while moving) the end was ~1 m off, and the 8.5e-4 rad/s
// calibration error of GentleStart... below gives 0.32 m.
TEST_P(MrioEkfCircle, TracksTheCircleAfterAShortStandstill) { checkCircleRun(GetParam(), CircleRun{}, {}); }

// The same circle with a gentle start: 2 s to reach 0.5 m/s. For ~0.5 s the robot creeps below the
// detector's moving_speed (0.08 m/s) while already turning at up to 0.016 rad/s with a quiet IMU, so
// the slots look like standstill; fed to the zero-rate update, that yaw rate went into the gyro bias
// (measured before the standstill gates: z bias error 8.5e-4 rad/s, final 2D error 0.32 m). The
// chi-square gates on the zero-rate and zero-velocity pseudo-measurements refuse those slots:
// measured 6.6e-5 rad/s and 0.015 m (3d), so the bounds are those of the short-standstill test above.
TEST_P(MrioEkfCircle, GentleStartDoesNotCorruptTheGyroBias) {
  CircleRun run;
  run.ramp = 2.0;
  CircleChecks checks;
  checks.max_final_2d = 0.1;
  checks.max_gyro_bias_z_error = 3e-4;
  checkCircleRun(GetParam(), run, checks);
}

INSTANTIATE_TEST_SUITE_P(Modes, MrioEkfCircle,
                         ::testing::Values(Case{"3d", false}, Case{"2d", false}, Case{"3d", true}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           return "mode" + info.param.mode +
                                  (info.param.rotated_imu ? "_imu_upside_down" : "");
                         });

// No standstill at all: the run starts moving. It must initialise from the first radar velocity and
// say so; the speed then follows the radar.
TEST(MrioEkf, InitialisesWhileMovingWhenThereIsNoStandstill) {
  CircleRun run;
  run.t_static = -10.0;  // moving at full speed from the first sample
  run.end = 10.0;
  SimOptions so;
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult r = runEstimator("3d", run, so, rig, -1.0);
  ASSERT_FALSE(r.notes.empty());
  EXPECT_NE(r.notes.front().find("while moving"), std::string::npos) << r.notes.front();
  EXPECT_LT(r.init_time_s, 0.2);  // the first slot at 0.05 s
  ASSERT_FALSE(r.outputs.empty());
  EXPECT_NEAR(r.outputs.back().state.v_b.x(), 0.5, 0.03);
}

// The run summary says how well standstills calibrated the yaw-rate bias: 6 s at rest, then the
// circle. The calibrated time is the initialisation window (0.4 s) plus the standstill after it less
// its trimmed edges (0.8 s settle, 0.6 s lookahead): measured 4.9 s. At 200 Hz with 2e-4 rad/s/sqrt(Hz)
// the per-sample scatter is 2.83e-3 rad/s, so ~980 samples bound the bias to ~9e-5 rad/s = 0.0052 deg/s,
// which the test derives from the reported seconds. A note
// that counted the wrong samples (all standstill IMU samples, or slots instead of samples) or forgot the
// square root misses the 30 % band. Without a standstill the note must say there was no calibration.
double numberAfter(const std::string& text, const std::string& key) {
  const std::size_t at = text.find(key);
  if (at == std::string::npos) return std::nan("");
  return std::stod(text.substr(at + key.size()));
}

// A back end sees only the slots after the front end's initialisation. When the recording starts at
// rest, the front end's records say how long the standstill has lasted (SlotTerms::standstill_age_s),
// so the window does not take the first slot for its start. Here the data start at rest at t = 0:
// every quiet slot before the robot moves carries an age of its time since the data began, to the
// detector's window.
TEST(MrioEkf, SlotRecordsSayHowLongTheStandstillHasLasted) {
  CircleRun run;
  run.t_static = 4.0;
  run.end = 6.0;
  SimOptions so;
  const Rig rig = fourRadarRig(so.T_bi);
  MrioEkf ekf(defaultMrioEkfOptions(), rig);
  ekf.setRecordSlots(true);
  play(ekf, simulate(run, rig, so));
  const Timestamp t0 = fromSeconds(1000.0);
  int quiet_at_rest = 0;
  double first_age = -1.0;
  for (const MrioEkf::SlotRecord& rec : ekf.takeSlotRecords()) {
    const double t = toSeconds(rec.t - t0);
    if (!rec.terms.quiet || t > run.t_static) continue;
    ++quiet_at_rest;
    if (first_age < 0.0) first_age = rec.terms.standstill_age_s;
    EXPECT_NEAR(rec.terms.standstill_age_s, t, 0.45) << "slot at " << t << " s";
  }
  EXPECT_GT(quiet_at_rest, 20);
  // The first quiet slot comes after the initialisation (init_static_s = 0.5 s of standstill).
  EXPECT_GE(first_age, defaultMrioEkfOptions().standstill.init_static_s);
}

TEST(MrioEkf, RunSummarySaysHowWellStandstillsCalibratedTheHeading) {
  CircleRun run;
  run.t_static = 6.0;
  run.end = 20.0;
  SimOptions so;
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult r = runEstimator("3d", run, so, rig, 6.0);
  ASSERT_FALSE(r.notes.empty());
  const std::string& note = r.notes.back();
  std::cout << note << "\n";
  ASSERT_EQ(note.rfind("heading: gyro calibrated on ", 0), 0u) << note;
  const double seconds = numberAfter(note, "calibrated on ");
  EXPECT_GT(seconds, 3.0) << note;
  EXPECT_LT(seconds, 5.5) << note;
  EXPECT_NE(note.find("(1 stop)"), std::string::npos) << note;
  const double sample_sigma = so.gyro_noise * std::sqrt(200.0);
  const double expected_deg_s = sample_sigma / std::sqrt(seconds * 200.0) / kRadPerDeg;
  EXPECT_NEAR(numberAfter(note, "yaw-rate bias to "), expected_deg_s, 0.3 * expected_deg_s) << note;
  // The note before it: what the position coupling moved (one standstill, before any driving: ~0).
  ASSERT_GE(r.notes.size(), 2u);
  const std::string& coupling = r.notes[r.notes.size() - 2];
  ASSERT_EQ(coupling.rfind("position coupling (stage1.position_coupling all)", 0), 0u) << coupling;
  EXPECT_LT(numberAfter(coupling, "by up to "), 0.01) << coupling;
  EXPECT_NE(coupling.find("of 1 standstill"), std::string::npos) << coupling;

  CircleRun moving;
  moving.t_static = -10.0;
  moving.end = 10.0;
  const RunResult m = runEstimator("3d", moving, so, rig, -1.0);
  ASSERT_FALSE(m.notes.empty());
  EXPECT_EQ(m.notes.back().rfind("heading: no standstill gyro calibration", 0), 0u) << m.notes.back();
}

// A short standstill (1.5 s) with static clutter removal: the radars of the robot at rest report
// only ghosts and people (4 points of random Doppler per scan). Their least-squares velocities read
// metres per second with sigmas of metres per second, and two in a row agree within those sigmas.
// They must neither start a moving filter nor veto the standstill: the filter initialises on the
// standstill and ends within 0.1 m (measured 0.05 m: 0.4 s of gyro calibration). Started on the
// ghosts (radar_moving_max_sigma set out of the way), it starts at metres per second in a random
// direction and its gyro bias learns the difference: measured 1.8 m off at the end.
TEST(MrioEkf, GhostsAroundARobotAtRestDoNotStartAMovingFilter) {
  CircleRun run;
  run.t_static = 1.5;
  run.end = 20.0;
  SimOptions so;
  so.clutter_gate = 0.0625;
  so.ghosts_until = 1.5;
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult r = runEstimator("3d", run, so, rig, 1.5);
  ASSERT_FALSE(r.notes.empty());
  EXPECT_NE(r.notes.front().find("on a standstill"), std::string::npos) << r.notes.front();
  EXPECT_LT(r.final_error_2d, 0.1);
  MrioEkfOptions trusting;
  trusting.radar_moving_max_sigma = 1e9;
  const RunResult t = runEstimator("3d", run, so, rig, 1.5, trusting);
  std::cout << "ghosts at rest: final 2D error " << r.final_error_2d << " m; started on the ghosts "
            << t.final_error_2d << " m (" << t.notes.front() << ")\n";
  EXPECT_GT(t.final_error_2d, 5.0 * r.final_error_2d);
}

// An IMU that reports a constant orientation with zero covariance (a driver filling in a default)
// is checked against gravity at the initial standstill. The robot drives on a level floor, so
// identity (IMU upright, as mounted here) has the right tilt and is kept; 10 deg of roll contradicts
// gravity by 10 deg, beyond ahrs_max_tilt_error_deg (5), and is dropped with a note. Dropped, the
// run ends where the run without any orientation ends (within 2 cm); taken, the false tilt puts
// 1.7 m/s^2 of gravity into the horizontal: measured 9.2 m off after the 27 s circle.
TEST(MrioEkf, AnOrientationThatContradictsGravityIsNotUsed) {
  CircleRun run;
  run.end = 30.0;
  SimOptions so;
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult none = runEstimator("3d", run, so, rig, 3.0);
  so.reported_q_wi = Eigen::Quaterniond::Identity();
  const RunResult level = runEstimator("3d", run, so, rig, 3.0);
  so.reported_q_wi = Eigen::Quaterniond(Eigen::AngleAxisd(10.0 * kRadPerDeg, Vec3::UnitX()));
  const RunResult tilted = runEstimator("3d", run, so, rig, 3.0);
  MrioEkfOptions trusting;
  trusting.ahrs_max_tilt_error_deg = 90.0;
  const RunResult trusted = runEstimator("3d", run, so, rig, 3.0, trusting);
  const auto dropped = [](const RunResult& r) {
    return std::any_of(r.notes.begin(), r.notes.end(),
                       [](const std::string& n) { return n.rfind("IMU orientation not used", 0) == 0; });
  };
  std::cout << "final 2D error: no orientation " << none.final_error_2d << " m, level "
            << level.final_error_2d << ", 10 deg off and dropped " << tilted.final_error_2d
            << ", 10 deg off and used " << trusted.final_error_2d << " (z " << trusted.final_error_z << ")\n";
  EXPECT_FALSE(dropped(level));
  EXPECT_TRUE(dropped(tilted));
  EXPECT_FALSE(dropped(trusted));
  EXPECT_NEAR(tilted.final_error_2d, none.final_error_2d, 0.02);
  EXPECT_GT(trusted.final_error_2d, 1.0);
}

// A driver that publishes nothing when clutter removal leaves no point: during the 4 s stop (and
// the 3 s at the start, before any scan) no scan arrives. The stop is still a standstill: after 3
// radar periods of silence every radar counts as having sent an empty scan each period, so the stop
// gets its zero-velocity and zero-rate updates (4 s less 1.4 s of trimmed edges: ~26 slots). Without
// that the filter coasts on the IMU through the stop and its gyro bias learns nothing there:
// measured 0.14 m off at the end, against 0.04 m.
TEST(MrioEkf, RadarsThatPublishNothingAtRestStillShowTheStop) {
  StopAndGoRun run;
  SimOptions so;
  so.clutter_gate = 0.0625;
  so.doppler_sigma = 0.005;  // no noisy static point passes the gate at rest
  so.publish_empty_scans = false;
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult filled = runEstimator("3d", run, so, rig, 3.0);
  MrioEkfOptions off;
  off.missing_scans_after_periods = 0.0;
  const RunResult coasted = runEstimator("3d", run, so, rig, 3.0, off);
  std::cout << "stop without published scans: " << filled.stats.counter("radar/missing_scans_filled")
            << " scans filled in, zero-rate updates " << filled.stats.counter("standstill/zero_rate_updates")
            << " (off: " << coasted.stats.counter("standstill/zero_rate_updates") << "), final error "
            << filled.final_error_2d << " m (off: " << coasted.final_error_2d << ")\n";
  EXPECT_GT(filled.stats.counter("radar/missing_scans_filled"), 4 * 25);
  EXPECT_GE(filled.stats.counter("standstill/zero_rate_updates"), 20);
  EXPECT_EQ(coasted.stats.counter("standstill/zero_rate_updates"), 0);
  EXPECT_EQ(coasted.stats.counter("radar/missing_scans_filled"), 0);
  EXPECT_LT(filled.final_error_2d, 0.07);
  EXPECT_LT(filled.final_error_2d, 0.5 * coasted.final_error_2d);
}

// A skid-steer robot turning on the spot: 3 s at rest, 10 s at 0.3 rad/s about its body origin
// (2.85 rad in all), 3 s at rest. The body origin does not move, so the radar's lever-arm-compensated
// Doppler says zero velocity and the IMU is quiet (constant rate); the robot is nevertheless not
// standing still. Gyro noise over 13 s of integration is ~1e-3 rad, so the heading must end within
// 0.02 rad of the truth and the gyro z bias within 5e-4 rad/s. Taken for a standstill, the turn goes
// into the gyro bias through the zero-rate updates: measured yaw error -3.07 rad (the heading does not
// follow the turn at all), gyro bias z 0.19 rad/s; with the rotation check suggested above (scratch
// copy) 2e-4 rad and 3.9e-3 rad/s.
TEST(MrioEkf, TurningOnTheSpotIsNotAStandstill) {
  SpinRun run;
  SimOptions so;
  const Rig rig = fourRadarRig(so.T_bi);
  for (const std::string mode : {"3d", "2d"}) {
    const RunResult r = runEstimator(mode, run, so, rig, 3.0);
    ASSERT_FALSE(r.outputs.empty());
    const NavState& last = r.outputs.back().state;
    const double yaw_error = wrapAngle(yawOf(last.q_wb) - run.yaw(toSeconds(last.t) - 1000.0));
    std::cout << "spin on the spot, mode " << mode << ": yaw error " << yaw_error << " rad, gyro bias z "
              << last.gyro_bias.z() << " (truth " << so.gyro_bias_i.z() << "), position error "
              << last.p_wb.head<2>().norm() << " m\n";
    EXPECT_LT(std::abs(yaw_error), 0.02) << mode;
    EXPECT_NEAR(last.gyro_bias.z(), so.gyro_bias_i.z(), 5e-4) << mode;
    EXPECT_LT(last.p_wb.head<2>().norm(), 0.05) << mode;
  }
}

// Turning on the spot with static clutter removal: at 0.1 rad/s the radars (0.2-0.3 m lever arms)
// move at 0.02-0.03 m/s, below the 0.0625 m/s clutter gate, so every scan comes back empty. That
// says every radar moves slower than the gate: v_b = 0 within zero_doppler_abs + |omega x p_br|.
// Without it the filter coasts on the IMU for 10 s with its unconverged accelerometer offset
// (truth 0.15, -0.10, 0.08 m/s^2); measured: 0.002 m with the silent-radar update, 3.0 m without.
TEST(MrioEkf, SilentRadarsWhileTurningOnTheSpotHoldThePosition) {
  SpinRun run;
  run.rate = 0.1;
  SimOptions so;
  so.clutter_gate = 0.0625;
  so.doppler_sigma = 0.01;
  const Rig rig = fourRadarRig(so.T_bi);
  std::vector<MrioEkfOptions> options(2);
  options[1].silent_radar_min_radars = 0;
  double errors[2];
  for (int k = 0; k < 2; ++k) {
    const RunResult r = runEstimator("3d", run, so, rig, 3.0, options[static_cast<std::size_t>(k)]);
    ASSERT_FALSE(r.outputs.empty());
    errors[k] = r.max_error_2d;
    std::cout << (k == 0 ? "silent-radar update" : "without") << ": max 2D error " << errors[k] << " m, "
              << r.stats.counter("radar/silent_slot_updates") << " silent slots\n";
    if (k == 0) {
      EXPECT_GT(r.stats.counter("radar/silent_slot_updates"), 50);
    }
  }
  EXPECT_LT(errors[0], 0.05);
  EXPECT_GT(errors[1], 4.0 * errors[0]);
}

// The same silence while driving (radars that see nothing for 2 s at 0.5 m/s, e.g. an open hall):
// the filter is confident of its speed, so the v_b = 0 of silent radars fails its gate and is not
// taken; the filter coasts on the IMU for those 2 s. Taken, it stops the robot: measured 0.77 m off
// at the end with stage1.velocity_gate_chi2 = 0 (no gate), 0.009 m with it.
TEST(MrioEkf, SilentRadarsWhileDrivingAreNotAStop) {
  CircleRun run;
  run.end = 30.0;
  SimOptions so;
  so.blind_from = 20.0;
  so.blind_to = 22.0;
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult r = runEstimator("3d", run, so, rig, 3.0);
  ASSERT_FALSE(r.outputs.empty());
  std::cout << "blind 2 s while driving: final 2D error " << r.final_error_2d << " m, "
            << r.stats.counter("radar/silent_slot_gated") << " silent slots gated, "
            << r.stats.counter("radar/silent_slot_updates") << " taken\n";
  EXPECT_GT(r.stats.counter("radar/silent_slot_gated"), 15);
  EXPECT_EQ(r.stats.counter("radar/silent_slot_updates"), 0);
  EXPECT_LT(r.final_error_2d, 0.1);
}

// The front radar alone, cruising straight at 0.5 m/s from 4 s to 40 s, scatterers all the way.
struct LoneRadarCruise {
  StopAndGoRun run;
  SimOptions so;
  Rig rig;
  LoneRadarCruise() {
    run.t_stop = 1e3;  // no stop
    run.end = 40.0;
    so.landmarks_x_max = 30.0;
    rig.T_bi = so.T_bi;
    rig.radars.push_back(radar("front", 0.0, 0.0, {0.30, 0.00, 0.15}));
  }
};

// One radar (the front one) while cruising straight at 0.5 m/s, where the IMU is as quiet as at
// rest, with every 15th frame too sparse to solve (as the second simulator's front radar has):
// such a slot must not make the robot "static". Before the fix the detector forgot the "moving"
// at every such slot, the filter's gate refused the zero velocity, but the refusals were counted
// across the drive, so the sixth one was forced: the filter stopped at 0.5 m/s and ended 9 m off.
TEST(MrioEkf, ASparseFrameOfASingleRadarIsNotAStop) {
  LoneRadarCruise c;
  c.so.sparse_every = 15;
  const auto& [run, so, rig] = c;
  for (const std::string mode : {"2d", "3d"}) {
    const RunResult r = runEstimator(mode, run, so, rig, 3.0);
    ASSERT_FALSE(r.outputs.empty());
    std::cout << mode << ": one radar, a sparse frame every 1.5 s: final 2D error " << r.final_error_2d
              << " m (of 18.5 m), " << r.stats.counter("standstill/zero_velocity_gated")
              << " standstills gated\n";
    EXPECT_LT(r.final_error_2d, 0.2) << mode;
    // No false standstill is even attempted while cruising.
    EXPECT_EQ(r.stats.counter("standstill/zero_velocity_gated"), 0) << mode;
  }
}

// The same lone radar blind for 1.5 s while cruising (a side radar along a featureless wall): the
// detector says "static" once the last "moving" has expired, Stage I's gate refuses the zero
// velocity, and at 0.5 m/s a run of refusals is not forced (zero_velocity_max_forced_speed): a stop
// would have shown in the IMU. The filter coasts on the IMU. Forced, it stopped: 9.8 m off at the
// end (measured with zero_velocity_max_forced_speed = 10).
TEST(MrioEkf, ABlindSpellOfASingleRadarWhileCruisingIsNotAStop) {
  LoneRadarCruise c;
  c.so.blind_from = 20.0;
  c.so.blind_to = 21.5;
  const auto& [run, so, rig] = c;
  MrioEkfOptions forcing = defaultMrioEkfOptions();
  forcing.stage1.zero_velocity_max_forced_speed = 10.0;
  for (const std::string mode : {"2d", "3d"}) {
    const RunResult r = runEstimator(mode, run, so, rig, 3.0);
    const RunResult f = runEstimator(mode, run, so, rig, 3.0, forcing);
    ASSERT_FALSE(r.outputs.empty());
    std::cout << mode << ": one radar blind 1.5 s at 0.5 m/s: final 2D error " << r.final_error_2d << " m, "
              << r.stats.counter("standstill/zero_velocity_gated")
              << " standstills gated; forced: " << f.final_error_2d << " m\n";
    EXPECT_LT(r.final_error_2d, 0.2) << mode;
    EXPECT_GT(r.stats.counter("standstill/zero_velocity_gated"), 5)
        << mode << ": the blind spell never looked static";
    EXPECT_GT(f.final_error_2d, 5.0 * r.final_error_2d) << mode << ": forcing should have stopped the filter";
  }
}

// The yardstick must not be broken by one frame: after a 1 s blind spell a single slot whose points
// all read a ghost velocity (2.1 m/s off) is not taken until the next slot confirms it. Taken and
// held until the speed limit lets the truth back in (0.4 s), it added 0.37 m here.
TEST(DeadReckoning, IgnoresASingleGhostSlotAfterABlindSpell) {
  CircleRun run;
  run.end = 25.0;
  SimOptions so;
  so.blind_from = 19.0;
  so.blind_to = 20.0;
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult clean = runEstimator("3d", run, so, rig, 3.0, defaultMrioEkfOptions(), "dead-reckoning");
  so.ghost_at = 20.0;
  const RunResult ghost = runEstimator("3d", run, so, rig, 3.0, defaultMrioEkfOptions(), "dead-reckoning");
  ASSERT_FALSE(clean.outputs.empty());
  ASSERT_FALSE(ghost.outputs.empty());
  std::cout << "dead reckoning final 2D error: " << clean.final_error_2d << " m clean, "
            << ghost.final_error_2d << " m with the ghost slot\n";
  EXPECT_GE(ghost.stats.counter("radar/implausible_velocity"), 1);
  EXPECT_LT(std::abs(ghost.final_error_2d - clean.final_error_2d), 0.05);
}

// A mid-run stop behind static clutter removal, where the radars see only ghosts and people (4
// points of random Doppler per scan; found on an independently written simulator): their solves
// read metres per second with sigmas of tenths, and two in a row often agree. The yardstick must
// hold the stop: uncertain solves (radar_max_sigma) are neither its velocity nor a "moving"
// verdict, and a slot of silent radars at a crawl is a stop. Measured: 0.037 m with the ghosts,
// 0.038 m without, 0.88 m taking them. The gyro bias is the start standstill's mean (truth 0.004
// rad/s on z; the mean of its first interior sample, 2e-4, once ended that standstill as a "turn"
// and left the heading drifting: 0.2 m off here).
TEST(DeadReckoning, HoldsAStopWhereOnlyGhostsMove) {
  StopAndGoRun run;
  SimOptions so;
  so.clutter_gate = 0.0625;
  so.doppler_sigma = 0.005;  // no noisy static point passes the gate at rest
  so.ghosts_from = run.t_stop + 1.0;
  so.ghosts_until = run.t_stop + 1.0 + run.hold;
  const Rig rig = fourRadarRig(so.T_bi);
  const RunResult held = runEstimator("3d", run, so, rig, 3.0, defaultMrioEkfOptions(), "dead-reckoning");
  SimOptions quiet = so;
  quiet.ghosts_until = -1.0;
  const RunResult clean = runEstimator("3d", run, quiet, rig, 3.0, defaultMrioEkfOptions(), "dead-reckoning");
  EstimatorSettings trusting;
  trusting.dead_reckoning.radar_max_sigma = 1e9;
  const RunResult taken = runSettings("dead-reckoning", trusting, run, so, rig);
  std::cout << "dead reckoning through a stop with ghosts: final 2D error " << held.final_error_2d
            << " m; without ghosts " << clean.final_error_2d << " m; taking the ghosts "
            << taken.final_error_2d << " m\n";
  EXPECT_GT(held.stats.counter("radar/uncertain_velocity"), 20);
  EXPECT_GT(held.stats.counter("radar/silent_stops"), 10);
  ASSERT_FALSE(held.outputs.empty());
  EXPECT_NEAR(held.outputs.back().state.gyro_bias.z(), so.gyro_bias_i.z(), 3e-4);
  EXPECT_LT(held.final_error_2d, 0.05);
  EXPECT_GT(taken.final_error_2d, 5.0 * held.final_error_2d);
}

// A person walks past the stopped robot in view of one radar (5 coherent points per scan for 2 s;
// clutter removal has deleted the walls): a certain, plausible solve of 0.6 m/s. Leaving a stop
// takes the walls, seen by most radars (start_min_radars), so the yardstick holds the stop.
// Measured: 0.037 m at the end with the person, 0.038 m without, 1.71 m with start_min_radars 0.
TEST(DeadReckoning, APersonPastTheStoppedRobotDoesNotStartIt) {
  StopAndGoRun run;
  SimOptions so;
  so.clutter_gate = 0.0625;
  so.doppler_sigma = 0.005;
  so.person_radar = 1;
  so.person_from = run.t_stop + 1.5;
  so.person_until = run.t_stop + 3.5;
  const Rig rig = fourRadarRig(so.T_bi);
  SimOptions nobody = so;
  nobody.person_radar = -1;
  EstimatorSettings settings;
  const RunResult held = runSettings("dead-reckoning", settings, run, so, rig);
  const RunResult clean = runSettings("dead-reckoning", settings, run, nobody, rig);
  settings.dead_reckoning.start_min_radars = 0;
  const RunResult taken = runSettings("dead-reckoning", settings, run, so, rig);
  std::cout << "dead reckoning, a person past the stop: " << held.final_error_2d << " m held, "
            << clean.final_error_2d << " m without the person, " << taken.final_error_2d << " m taken\n";
  EXPECT_GT(held.stats.counter("radar/start_without_support"), 5);
  EXPECT_LT(held.final_error_2d, clean.final_error_2d + 0.05);
  EXPECT_GT(taken.final_error_2d, held.final_error_2d + 0.2) << "the person's velocity was never a risk";
}

TEST(MrioEkf, FactoryRejectsUnknownEstimatorListingTheKnownOnes) {
  const Rig rig = fourRadarRig(Pose3{});
  const EstimatorSettings defaults;
  try {
    createEstimator("mrio-kalman", defaults, rig);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("'mrio-kalman'"), std::string::npos) << what;
    EXPECT_NE(what.find("mrio-ekf"), std::string::npos) << what;
  }
  const std::vector<std::string> names = availableEstimators();
  EXPECT_NE(std::find(names.begin(), names.end(), "mrio-ekf"), names.end());
  // Every estimator but the offline smoother can run live; each reports its own name.
  EXPECT_THROW(estimatorRunsLive("mrio-kalman"), std::invalid_argument);
  for (const std::string& name : names) {
    const std::unique_ptr<Estimator> est = createEstimator(name, defaults, rig);
    EXPECT_EQ(est->name(), name);
    EXPECT_EQ(estimatorRunsLive(name), name != "mrio-batch") << name;
  }
  EXPECT_NE(std::find(names.begin(), names.end(), "mrio-batch"), names.end());
  // A rig without radars, and invalid options, are refused at construction.
  EXPECT_THROW(createEstimator("mrio-ekf", defaults, Rig{}), std::invalid_argument);
  EstimatorSettings bad;
  bad.mrio_ekf.stage2.mode = "4d";
  try {
    createEstimator("mrio-ekf", bad, rig);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("stage2.mode"), std::string::npos) << e.what();
  }
}

TEST(MrioEkf, RejectsScanOfUnknownRadarAndDropsOutOfOrderImu) {
  const Rig rig = fourRadarRig(Pose3{});
  const EstimatorSettings defaults;
  std::unique_ptr<Estimator> est = createEstimator("mrio-ekf", defaults, rig);
  RadarScan scan;
  scan.radar_id = 7;
  EXPECT_THROW(est->addRadarScan(scan), std::invalid_argument);
  ImuSample a, b;
  a.t = fromSeconds(1.0);
  b.t = fromSeconds(0.5);
  est->addImu(a);
  est->addImu(b);
  EXPECT_EQ(est->stats().counter("imu/samples"), 1);
  EXPECT_EQ(est->stats().counter("imu/out_of_order_dropped"), 1);
}

}  // namespace
}  // namespace mrio
