// Physics self-tests: derivatives, radar Doppler and IMU against the ground truth they claim to measure.
#include <gtest/gtest.h>

#include <cmath>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "sim/sim_fixtures.h"

namespace mrio::sim {
namespace {

using testing::baseOptions;
using testing::shortLoop;
using testing::shortLoopNoiseFree;

Scenario scenario(const std::string& name, double scale = 1.0, std::uint64_t seed = 3) {
  ScenarioOptions o;
  o.name = name;
  o.duration_scale = scale;
  o.seed = seed;
  return makeScenario(o);
}

// Velocity, acceleration, angular rate and angular acceleration equal the numerical derivatives of
// position, velocity, attitude and angular rate: the IMU generated from them integrates to the pose.
TEST(SimMotion, AnalyticDerivativesMatchNumericalOnes) {
  for (const std::string& name : scenarioNames()) {
    const Scenario sc = scenario(name);
    const Motion& m = *sc.motion;
    const double h = 1e-4;
    double worst_v = 0.0, worst_a = 0.0, worst_w = 0.0, worst_alpha = 0.0;
    for (double t = 0.0; t < m.duration(); t += 0.731) {
      const BodyState a = m.state(t - h), b = m.state(t), c = m.state(t + h);
      worst_v = std::max(worst_v, ((c.p_w - a.p_w) / (2 * h) - b.v_w).norm());
      worst_a = std::max(worst_a, ((c.v_w - a.v_w) / (2 * h) - b.a_w).norm());
      const Eigen::Vector3d w_num = logSO3(a.R_wb.transpose() * c.R_wb) / (2 * h);
      worst_w = std::max(worst_w, (w_num - b.omega_b).norm());
      worst_alpha = std::max(worst_alpha, ((c.omega_b - a.omega_b) / (2 * h) - b.alpha_b).norm());
    }
    EXPECT_LT(worst_v, 1e-6) << name;
    EXPECT_LT(worst_a, 1e-4) << name;
    EXPECT_LT(worst_w, 1e-6) << name;
    EXPECT_LT(worst_alpha, 1e-3) << name;
  }
}

TEST(SimMotion, PlatformLimitsAndStandstills) {
  for (const std::string& name : scenarioNames()) {
    const Scenario sc = scenario(name);
    const Motion& m = *sc.motion;
    double vmax = 0.0, amax = 0.0, lateral = 0.0;
    for (double t = 0.0; t < m.duration(); t += 0.05) {
      const BodyState st = m.state(t);
      vmax = std::max(vmax, st.v_w.norm());
      amax = std::max(amax, std::abs(m.speed().eval(t).d1));
      // No lateral slip: the velocity lies along the body x axis (up to the small rocking and vibration).
      const Eigen::Vector3d v_b = st.R_wb.transpose() * st.v_w;
      lateral = std::max(lateral, std::abs(v_b.y()));
    }
    EXPECT_LE(vmax, 0.71) << name;
    EXPECT_LE(amax, 0.26) << name;
    EXPECT_LT(lateral, 0.005) << name;
    ASSERT_GE(sc.standstills.size(), 3u) << name << ": start, mid-run and end";
    EXPECT_GE(sc.motion_start, 5.0) << name;
    EXPECT_LE(sc.motion_start, 8.0) << name;
    for (const Interval& i : sc.standstills) {
      const BodyState st = m.state(0.5 * (i.begin + i.end));
      EXPECT_LT(st.v_w.norm(), 1e-12) << name;
      EXPECT_LT(st.omega_b.norm(), 1e-12) << name;
    }
  }
  // The start of motion varies with the seed.
  EXPECT_NE(scenario("tunnel_loop", 1.0, 1).motion_start, scenario("tunnel_loop", 1.0, 2).motion_start);
}

TEST(SimMotion, ScenarioSizes) {
  const Scenario loop = scenario("tunnel_loop");
  EXPECT_GT(loop.path_length, 97.0);
  EXPECT_LT(loop.path_length, 115.0);
  const Scenario slope = scenario("slope");
  EXPECT_GT(slope.path_length, 160.0);
  EXPECT_LT(slope.path_length, 180.0);
  EXPECT_GE(scenario("long").path_length, 300.0);
  // The loop closes: the end pose is the start pose.
  const BodyState a = loop.motion->state(0.0), b = loop.motion->state(loop.duration());
  EXPECT_LT((a.p_w - b.p_w).norm(), 1e-6);
  EXPECT_LT(std::abs(wrapAngle(yawOf(a.R_wb) - yawOf(b.R_wb))), 1e-6);
  EXPECT_LT(a.p_w.norm(), 1e-9) << "the odometry frame starts at the first pose";
  // Slope: climbs 10-15 % and turns around on the spot at the top.
  double zmax = 0.0, grade = 0.0;
  for (double t = 0.0; t < slope.duration(); t += 0.2) {
    const BodyState st = slope.motion->state(t);
    zmax = std::max(zmax, st.p_w.z());
    if (st.speed > 0.2) grade = std::max(grade, std::abs(st.v_w.z()) / std::hypot(st.v_w.x(), st.v_w.y()));
  }
  EXPECT_GT(grade, 0.095);
  EXPECT_LT(grade, 0.16);
  EXPECT_GT(zmax, 5.0);
  ASSERT_EQ(slope.pivots.size(), 1u);
  const double yaw0 = yawOf(slope.motion->state(slope.pivots[0].begin).R_wb);
  const double yaw1 = yawOf(slope.motion->state(slope.pivots[0].end).R_wb);
  EXPECT_NEAR(std::abs(wrapAngle(yaw1 - yaw0)), M_PI, 0.02);
  const BodyState end = slope.motion->state(slope.duration());
  EXPECT_LT(end.p_w.norm(), 1e-6) << "back where it started";
}

// Standing on the steep ramp, the accelerometer sees the gravity component along the slope from
// the body's pitch alone.
TEST(SimImu, GravityProjectionOnSlopeComesFromAttitude) {
  const Scenario sc = scenario("slope");
  const Pose3 T_bi = loadSimRig(testing::configPath("rig_six_radar.yaml")).T_bi;
  bool found = false;
  for (const Interval& i : sc.standstills) {
    const BodyState st = sc.motion->state(0.5 * (i.begin + i.end));
    if (std::abs(pitchOf(st.R_wb)) < 0.05) continue;
    found = true;
    Eigen::Vector3d f_i, w_i;
    ImuSimulator::ideal(st, T_bi, &f_i, &w_i);
    const Eigen::Vector3d f_b = T_bi.R() * f_i;
    EXPECT_NEAR(f_b.norm(), kGravity, 1e-9);
    EXPECT_NEAR(f_b.x(), kGravity * std::sin(-pitchOf(st.R_wb)), 1e-9);
    EXPECT_GT(std::abs(f_b.x()), 0.9) << "steep: ~1.2 m/s^2 along the body on a 12 % grade";
    EXPECT_LT(f_i.z(), -9.0) << "the IMU is mounted upside down";
  }
  EXPECT_TRUE(found) << "the slope scenario stops on the ramp";
}

// Every static detection's Doppler is -d . v_r with v_r = R_br^T (v_b + w_b x p_br) from the true
// state at the radar's measurement time (conventions.h).
TEST(SimRadar, NoiseFreeDopplerMatchesTrueRadarVelocity) {
  const SimResult& r = shortLoopNoiseFree();
  std::size_t checked = 0, moving = 0;
  double worst = 0.0;
  for (const SimScan& scan : r.scans) {
    const BodyState st = r.state(toSeconds(scan.t - r.t0));
    const Pose3& T_br = r.options.rig.radars[static_cast<std::size_t>(scan.radar)].T_br;
    const Eigen::Vector3d v_b = st.R_wb.transpose() * st.v_w;
    const Eigen::Vector3d v_r = T_br.R().transpose() * (v_b + st.omega_b.cross(T_br.p));
    for (std::size_t k = 0; k < scan.points.size(); ++k) {
      const RadarPoint& p = scan.points[k];
      if (scan.kinds[k] == PointKind::kStatic || scan.kinds[k] == PointKind::kMirror) {
        worst = std::max(worst, std::abs(p.doppler - (-p.p_r.normalized().dot(v_r))));
        ++checked;
      } else {
        ++moving;
      }
    }
  }
  EXPECT_GT(checked, 5000u);
  EXPECT_GT(moving, 50u) << "people and multipath present";
  EXPECT_LT(worst, 1e-9);
}

// Exact IMU samples integrated with a plain midpoint strapdown from the true initial state
// reproduce the ground truth: the IMU and the poses describe the same motion.
void expectStrapdownReproducesGroundTruth(const SimResult& r, double horizon = 60.0, double tol_m = 0.03) {
  ASSERT_GT(r.duration, horizon);
  const Pose3& T_bi = r.options.rig.T_bi;
  const Eigen::Matrix3d R_bi = T_bi.R();
  const BodyState s0 = r.state(0.0);
  Eigen::Matrix3d R_wi = s0.R_wb * R_bi;
  Eigen::Vector3d p_i = s0.p_w + s0.R_wb * T_bi.p;
  Eigen::Vector3d v_i = s0.pointVelocity(T_bi.p);
  const Eigen::Vector3d g = gravityWorld();
  double worst_p = 0.0, worst_deg = 0.0, path = 0.0;
  Eigen::Vector3d last = s0.p_w;
  for (std::size_t k = 0; k + 1 < r.imu.size(); ++k) {
    const ImuSample& a = r.imu[k];
    const ImuSample& b = r.imu[k + 1];
    const double dt = toSeconds(b.t - a.t);
    const Eigen::Matrix3d R_next = R_wi * expSO3(0.5 * (a.gyro_i + b.gyro_i) * dt);
    const Eigen::Vector3d acc_a = R_wi * a.accel_i + g, acc_b = R_next * b.accel_i + g;
    p_i += v_i * dt + (2.0 * acc_a + acc_b) * dt * dt / 6.0;
    v_i += 0.5 * (acc_a + acc_b) * dt;
    R_wi = R_next;
    const double t = toSeconds(b.t - r.t0);
    if (t > horizon) break;
    const BodyState st = r.state(t);
    const Eigen::Matrix3d R_wb = R_wi * R_bi.transpose();
    const Eigen::Vector3d p_b = p_i - R_wb * T_bi.p;
    worst_p = std::max(worst_p, (p_b - st.p_w).norm());
    worst_deg = std::max(worst_deg, logSO3(st.R_wb.transpose() * R_wb).norm() * kDegPerRad);
    path += (st.p_w - last).norm();
    last = st.p_w;
  }
  EXPECT_GT(path, 20.0);
  EXPECT_LT(worst_p, tol_m) << r.scenario.name;
  EXPECT_LT(worst_deg, 0.1) << r.scenario.name;
}

TEST(SimImu, NoiseFreeStrapdownReproducesGroundTruth) {
  expectStrapdownReproducesGroundTruth(shortLoopNoiseFree());
  expectStrapdownReproducesGroundTruth(testing::shortLoopNoiseFree400Hz());
}

// Whole runs: the slope (climb, pivot turn on the spot at the top, descent with a stop on the ramp)
// and the long meander. The bound is the test integrator's own second-order error over minutes at
// 200 Hz (7 cm and 23 cm; a quarter of that at 400 Hz), attitude stays within 0.001 deg.
TEST(SimImu, NoiseFreeStrapdownOverWholeRuns) {
  for (const char* name : {"slope", "long"}) {
    SimOptions o = baseOptions(name, 1.0);
    o.noise_free = true;
    o.rig.radars.clear();
    const SimResult r = simulate(o);
    if (r.scenario.name == "slope") {
      EXPECT_EQ(r.scenario.pivots.size(), 1u);
    }
    expectStrapdownReproducesGroundTruth(r, r.duration - 0.1, 0.25);
  }
}

// The AHRS orientation of the noise-free run is the true IMU attitude (q_wb = q_wi q_bi^-1).
TEST(SimImu, NoiseFreeAhrsIsTrueAttitude) {
  const SimResult& r = shortLoopNoiseFree();
  for (std::size_t k = 0; k < r.imu.size(); k += 997) {
    const BodyState st = r.state(toSeconds(r.imu[k].t - r.t0));
    ASSERT_TRUE(r.imu[k].has_orientation);
    const Eigen::Quaterniond q_wb = r.imu[k].q_wi * r.options.rig.T_bi.q.conjugate();
    EXPECT_LT(q_wb.angularDistance(st.q_wb), 1e-9);
  }
}

TEST(SimImu, NoisyAhrsHasRealisticErrors) {
  const SimResult& r = shortLoop();
  double sum2 = 0.0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < r.imu.size(); k += 50) {
    const BodyState st = r.state(toSeconds(r.imu[k].t - r.t0));
    const Eigen::Matrix3d R_wb = (r.imu[k].q_wi * r.options.rig.T_bi.q.conjugate()).toRotationMatrix();
    const double droll = wrapAngle(rollOf(R_wb) - rollOf(st.R_wb));
    const double dpitch = wrapAngle(pitchOf(R_wb) - pitchOf(st.R_wb));
    sum2 += droll * droll + dpitch * dpitch;
    n += 2;
  }
  const double rms_deg = std::sqrt(sum2 / static_cast<double>(n)) * kDegPerRad;
  EXPECT_GT(rms_deg, 0.1);
  EXPECT_LT(rms_deg, 1.5);
}

}  // namespace
}  // namespace mrio::sim

namespace mrio::sim {
namespace {

// The barometer measures the true height: exact readings turned back into heights by the standard
// atmosphere's isothermal formula reproduce the ground truth's z (this short slope climbs 2 m); noisy ones
// scatter by the configured noise around it, and both read back through the bag reader.
TEST(SimBaro, ReadingsAreTheTrueHeightThroughTheBarometricFormula) {
  constexpr double kScaleHeight = 8.3144598 * 288.15 / (9.80665 * 0.0289644);
  for (const bool noise_free : {true, false}) {
    SimOptions o = baseOptions("slope", 0.2);
    o.noise_free = noise_free;
    o.rig = selectRadars(o.rig, "front");
    o.baro.enabled = true;
    const SimResult r = simulate(o);
    ASSERT_GT(r.pressure.size(), 1000u);
    EXPECT_NEAR(toSeconds(r.pressure[1].t - r.pressure[0].t), 1.0 / o.baro.rate_hz, 1e-9);
    double sum = 0.0, sum2 = 0.0, max_height = 0.0;
    for (const PressureSample& p : r.pressure) {
      const double h = -kScaleHeight * std::log(p.pressure_pa / o.baro.site_pressure_pa);
      const double z = r.scenario.motion->state(toSeconds(p.t - r.t0)).p_w.z();
      sum += h - z;
      sum2 += (h - z) * (h - z);
      max_height = std::max(max_height, z);
    }
    const double n = static_cast<double>(r.pressure.size());
    const double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
    EXPECT_GT(max_height, 1.5);
    if (noise_free) {
      EXPECT_LT(std::sqrt(sum2 / n), 1e-6);
    } else {
      EXPECT_NEAR(sd, o.baro.noise_m, 0.1 * o.baro.noise_m);
      EXPECT_LT(std::abs(mean), 0.2);  // the wander: 0.005 m/sqrt(s) over ~80 s
    }
  }
}

}  // namespace
}  // namespace mrio::sim
