// Sensor models: IMU bias drift and noise, profile loading, radar sparsity, clutter removal, ghosts.
#include <gtest/gtest.h>

#include <cmath>

#include "mrio/config/yaml_reader.h"
#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "sim/sim_fixtures.h"

namespace mrio::sim {
namespace {

using testing::configPath;

// A robot at rest, for driving the IMU model alone.
BodyState atRest(double t) {
  BodyState st;
  st.t = t;
  return st;
}

struct Drift {
  double max_change_4min = 0.0;  ///< largest axis change of the accel bias over 240 s [m/s^2]
  double max_change_10s = 0.0;
  double gyro_change = 0.0;
};

Drift accelDrift(const ImuProfile& p, std::uint64_t seed) {
  ImuSimulator imu(p, Pose3{}, false, Rng::stream(seed, "imu"));
  const double dt = 1.0 / p.rate_hz;
  BiasSample b0, b10, b240;
  for (int k = 0; k * dt <= 240.0 + 1e-9; ++k) {
    imu.sample(atRest(k * dt), fromSeconds(k * dt));
    if (k == 0) b0 = imu.bias();
    if (std::abs(k * dt - 10.0) < 0.5 * dt) b10 = imu.bias();
    b240 = imu.bias();
  }
  Drift d;
  d.max_change_4min = (b240.accel - b0.accel).cwiseAbs().maxCoeff();
  d.max_change_10s = (b10.accel - b0.accel).cwiseAbs().maxCoeff();
  d.gyro_change = (b240.gyro - b0.gyro).cwiseAbs().maxCoeff();
  return d;
}

// The cold-tunnel Pixhawk drift that breaks single-stage EKF-RIO: tenths of m/s^2 within minutes,
// slow enough that a short standstill calibration does not see it coming.
TEST(SimImuProfile, PixhawkAccelBiasDriftsTenthsOverMinutes) {
  const ImuProfile px = loadImuProfile(configPath("imu_pixhawk.yaml"));
  EXPECT_EQ(px.name, "pixhawk");
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const Drift d = accelDrift(px, seed);
    EXPECT_GT(d.max_change_4min, 0.1) << seed;
    EXPECT_LT(d.max_change_4min, 1.0) << seed;
    EXPECT_LT(d.max_change_10s, 0.06) << seed;
    EXPECT_LT(d.gyro_change, 2e-3) << seed << ": no appreciable gyro drift";
  }
  const Drift vn = accelDrift(loadImuProfile(configPath("imu_vn100.yaml")), 1);
  EXPECT_LT(vn.max_change_4min, 0.03) << "the VN-100 is temperature compensated";
}

TEST(SimImuProfile, WhiteNoiseFollowsTheDensity) {
  for (const char* file : {"imu_pixhawk.yaml", "imu_vn100.yaml"}) {
    ImuProfile p = loadImuProfile(configPath(file));
    ImuSimulator imu(p, Pose3{}, false, Rng::stream(5, "imu"));
    const int n = static_cast<int>(20.0 * p.rate_hz);
    std::vector<ImuSample> s;
    for (int k = 0; k < n; ++k) s.push_back(imu.sample(atRest(k / p.rate_hz), fromSeconds(k / p.rate_hz)));
    // Differences of consecutive samples cancel the slowly varying bias: var = 2 sigma^2.
    double ga = 0.0, gg = 0.0;
    for (int k = 1; k < n; ++k) {
      ga += (s[k].accel_i - s[k - 1].accel_i).squaredNorm();
      gg += (s[k].gyro_i - s[k - 1].gyro_i).squaredNorm();
    }
    const double sa = std::sqrt(ga / (2.0 * 3.0 * (n - 1))), sg = std::sqrt(gg / (2.0 * 3.0 * (n - 1)));
    EXPECT_NEAR(sa, p.accel.noise_density * std::sqrt(p.rate_hz), 0.05 * sa) << file;
    EXPECT_NEAR(sg, p.gyro.noise_density * std::sqrt(p.rate_hz), 0.05 * sg) << file;
    // At rest, the mean specific force is +g up.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const ImuSample& x : s) mean += x.accel_i;
    EXPECT_NEAR((mean / n).z(), kGravity, 0.3) << file;
  }
}

// The ConfigError message of `load()`, or "" when it loaded without one.
template <typename Load>
std::string configErrorOf(Load load) {
  try {
    load();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(SimImuProfile, StrictLoading) {
  EXPECT_NO_THROW(loadImuProfileFromString("name: x\nrate_hz: 100\n", "ok.yaml"));
  const std::string typo =
      configErrorOf([] { loadImuProfileFromString("name: x\naccel:\n  noise_densty: 1e-3\n", "typo.yaml"); });
  EXPECT_NE(typo.find("noise_densty"), std::string::npos) << "unknown key accepted? " << typo;
  EXPECT_THROW(loadImuProfileFromString("rate_hz: fast\n", "type.yaml"), ConfigError);
  EXPECT_THROW(loadImuProfileFromString("rate_hz: -5\n", "range.yaml"), ConfigError);
  EXPECT_THROW(loadImuProfileFromString("colour: red\n", "root.yaml"), ConfigError);
  EXPECT_EQ(loadNamedImuProfile("vn100").name, "vn100");
}

// A TI radar with static clutter removal sees (almost) nothing while the robot stands still.
TEST(SimRadar, StandingStillGivesAlmostNoPoints) {
  const SimResult& r = testing::shortLoop();
  const PointStats still = pointStats(r, -1, 0.0, r.scenario.motion_start - 0.1);
  ASSERT_GT(still.frames, 200u);
  EXPECT_EQ(still.by_kind[static_cast<int>(PointKind::kStatic)], 0u);
  EXPECT_EQ(still.by_kind[static_cast<int>(PointKind::kMultipath)], 0u);
  EXPECT_EQ(still.by_kind[static_cast<int>(PointKind::kMirror)], 0u);
  EXPECT_LT(still.mean, 1.0) << "only walking people remain";
  const PointStats moving = pointStats(r, -1, r.scenario.motion_start + 8.0, r.scenario.standstills[1].begin);
  EXPECT_GT(moving.mean, 5.0);
}

TEST(SimRadar, SparseFlickeringReturns) {
  const SimResult& r = testing::shortLoop();
  const double from = r.scenario.motion_start + 8.0, to = r.scenario.standstills[1].begin;
  for (std::size_t i = 0; i < r.options.rig.radars.size(); ++i) {
    const PointStats s = pointStats(r, static_cast<int>(i), from, to);
    EXPECT_GE(s.mean, 3.0) << r.options.rig.radars[i].name;
    EXPECT_LE(s.mean, 25.0) << r.options.rig.radars[i].name;
    EXPECT_LE(s.max, r.options.radar.max_points_max);
  }
  // Besides the walls: walking people, multipath near the robot and mirror images behind walls.
  const PointStats all = pointStats(r, -1, from, to);
  EXPECT_GT(all.by_kind[static_cast<int>(PointKind::kPerson)], 0u);
  EXPECT_GT(all.by_kind[static_cast<int>(PointKind::kMultipath)], 0u);
  EXPECT_GT(all.by_kind[static_cast<int>(PointKind::kMirror)], 0u);
}

TEST(SimRadar, MeasurementsLookLikeTheSensor) {
  const SimResult& r = testing::shortLoop();
  const RadarModelOptions& o = r.options.radar;
  std::vector<std::vector<Timestamp>> stamps(r.options.rig.radars.size());
  std::size_t n = 0;
  for (const SimScan& scan : r.scans) {
    stamps[static_cast<std::size_t>(scan.radar)].push_back(scan.t);
    const Pose3& T_br = r.options.rig.radars[static_cast<std::size_t>(scan.radar)].T_br;
    const BodyState st = r.state(scan.t_rel);
    const Eigen::Vector3d v_r =
        T_br.R().transpose() * (st.R_wb.transpose() * st.v_w + st.omega_b.cross(T_br.p));
    for (std::size_t k = 0; k < scan.points.size(); ++k) {
      const RadarPoint& p = scan.points[k];
      const double range = p.p_r.norm();
      EXPECT_GT(range, o.min_range - 5.0 * o.range_sigma);
      EXPECT_LT(range, o.max_range + 5.0 * o.range_sigma);
      // Quantised Doppler, never the removed zero bin.
      const double bins = p.doppler / o.doppler_resolution;
      EXPECT_NEAR(bins, std::round(bins), 1e-6);
      EXPECT_NE(std::lround(bins), 0);
      if (scan.kinds[k] == PointKind::kMultipath) {
        EXPECT_LT(range, 1.0 + 5.0 * o.range_sigma);
      }
      if (scan.kinds[k] == PointKind::kStatic) {
        // Noise and quantisation only: within a bin and a few sigma of the truth.
        EXPECT_LT(std::abs(p.doppler + p.p_r.normalized().dot(v_r)), 0.35);
      }
      ++n;
    }
  }
  EXPECT_GT(n, 5000u);
  // 10 Hz per radar with jitter, phases differ between radars.
  std::vector<double> phases;
  for (const auto& s : stamps) {
    ASSERT_GT(s.size(), 100u);
    for (std::size_t i = 1; i < s.size(); ++i) {
      const double dt = toSeconds(s[i] - s[i - 1]);
      EXPECT_NEAR(dt, 0.1, 0.012);
    }
    phases.push_back(std::fmod(toSeconds(s.front() - r.t0), 0.1));
  }
  std::sort(phases.begin(), phases.end());
  EXPECT_GT(phases.back() - phases.front(), 0.02);
}

// `mrio sim --radar-model FILE`: another radar (rate, Doppler bin) from a strict YAML file.
TEST(SimRadar, RadarModelFromYaml) {
  const RadarModelOptions o =
      loadRadarModelFromString("rate_hz: 20\ndoppler_resolution: 0.25\n", "radar.yaml");
  EXPECT_EQ(o.rate_hz, 20.0);
  EXPECT_EQ(o.doppler_resolution, 0.25);
  EXPECT_EQ(o.elevation_sigma_deg, RadarModelOptions{}.elevation_sigma_deg) << "unset keys keep defaults";
  const std::string typo =
      configErrorOf([] { loadRadarModelFromString("doppler_resolutoin: 0.25\n", "typo.yaml"); });
  EXPECT_NE(typo.find("typo.yaml"), std::string::npos) << "unknown key accepted? " << typo;
  EXPECT_NE(typo.find("doppler_resolutoin"), std::string::npos) << typo;
  EXPECT_THROW(loadRadarModelFromString("doppler_sigma: -0.1\n", "neg.yaml"), ConfigError);
  EXPECT_THROW(loadRadarModelFromString("max_range: .inf\n", "inf.yaml"), ConfigError);
  EXPECT_THROW(loadRadarModelFromString("multipath_rate: 1e9\n", "huge.yaml"), ConfigError);
  const std::string jitter =
      configErrorOf([] { loadRadarModelFromString("jitter_sigma_s: 0.5\n", "jitter.yaml"); });
  EXPECT_NE(jitter.find("jitter_sigma_s = 0.5"), std::string::npos)
      << "a jitter of 5 frame periods accepted? " << jitter;
  EXPECT_THROW(loadRadarModelFromString("min_range: 5\nmax_range: 2\n", "ranges.yaml"), ConfigError);

  SimOptions so = testing::baseOptions("tunnel_loop", 0.1);
  so.radar = o;
  const SimResult r = simulate(so);
  std::vector<Timestamp> front;
  std::size_t n = 0;
  for (const SimScan& scan : r.scans) {
    if (scan.radar == 0) front.push_back(scan.t);
    for (const RadarPoint& p : scan.points) {
      const double bins = p.doppler / 0.25;
      EXPECT_NEAR(bins, std::round(bins), 1e-6);
      ++n;
    }
  }
  ASSERT_GT(front.size(), 50u);
  EXPECT_GT(n, 500u);
  EXPECT_NEAR(toSeconds(front.back() - front.front()) / static_cast<double>(front.size() - 1), 0.05, 0.002);
}

// People's points carry their own velocity: their Doppler disagrees with the static-world prediction.
TEST(SimRadar, PeopleMoveOnTheirOwn) {
  const SimResult& r = testing::shortLoopNoiseFree();
  std::size_t people = 0, off = 0;
  for (const SimScan& scan : r.scans) {
    const Pose3& T_br = r.options.rig.radars[static_cast<std::size_t>(scan.radar)].T_br;
    const BodyState st = r.state(scan.t_rel);
    const Eigen::Vector3d v_r =
        T_br.R().transpose() * (st.R_wb.transpose() * st.v_w + st.omega_b.cross(T_br.p));
    for (std::size_t k = 0; k < scan.points.size(); ++k) {
      if (scan.kinds[k] != PointKind::kPerson) continue;
      ++people;
      if (std::abs(scan.points[k].doppler + scan.points[k].p_r.normalized().dot(v_r)) > 0.3) ++off;
    }
  }
  ASSERT_GT(people, 20u);
  EXPECT_GT(static_cast<double>(off) / static_cast<double>(people), 0.8);
}

}  // namespace
}  // namespace mrio::sim
