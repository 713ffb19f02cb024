// ekf-rio end to end: the documented published configuration is exactly the code's defaults, the
// shared real recording closes its loop within the measured band, and a short simulated six-radar
// tunnel loop is tracked.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>

#include "common/shared_data.h"
#include "common/temp_dir.h"
#include "mrio/config/yaml_reader.h"
#include "mrio/core/options_visitor.h"
#include "mrio/core/trajectory.h"
#include "mrio/core/trajectory_metrics.h"
#include "mrio/pipeline/compare.h"
#include "mrio/pipeline/run_config.h"
#include "mrio/pipeline/run_pipeline.h"
#include "mrio/sim/sim_io.h"
#include "mrio/sim/simulator.h"

namespace mrio {
namespace {

std::string echo(EkfRioOptions o) {
  JsonEchoVisitor v;
  visitOptions(v, o);
  return v.str();
}

// config/ekf_rio_published.yaml and config/x_rio_published.yaml document every option with its
// source: loading each through the strict run-config loader must give its published defaults (the
// struct defaults, xRioPublishedOptions()) field for field, so file and code cannot drift.
void expectConfigIsExactly(const std::string& file, const EkfRioOptions& expected) {
  SCOPED_TRACE(file);
  const RunConfig c = loadRunConfig(test::sourceFile(file));
  EXPECT_EQ(c.estimator, "ekf-rio");
  EXPECT_EQ(echo(c.estimators.ekf_rio), echo(expected));
  // Whatever the rig: the file names its published_defaults.
  Rig six;
  six.radars.resize(6);
  EXPECT_EQ(echo(estimatorSettingsFor(c, six).ekf_rio), echo(expected));
  // Every field is in the file (none falls back to a default silently): changing any default in
  // the file changes the loaded options.
  const std::string text = [&] {
    std::ifstream in(test::sourceFile(file));
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  JsonEchoVisitor v;
  EkfRioOptions d;
  visitOptions(v, d);
  std::size_t keys = 0;
  for (std::size_t pos = 0; (pos = v.str().find("\": ", pos)) != std::string::npos; ++pos) {
    const std::size_t start = v.str().rfind('"', pos - 1);
    const std::string key = v.str().substr(start + 1, pos - start - 1);
    EXPECT_NE(text.find(key + ":"), std::string::npos) << key << " is not documented in the config";
    ++keys;
  }
  EXPECT_GT(keys, 50u);
}

TEST(EkfRioConfig, PublishedConfigIsExactlyTheDefaults) {
  expectConfigIsExactly("config/ekf_rio_published.yaml", EkfRioOptions());
}

TEST(EkfRioConfig, XRioConfigIsExactlyXRiosDefaults) {
  expectConfigIsExactly("config/x_rio_published.yaml", xRioPublishedOptions());
  EXPECT_NE(echo(xRioPublishedOptions()), echo(EkfRioOptions()));
}

// A run config without published_defaults runs EKF-RIO's values on one radar and x-RIO's on
// several, each with the config's own keys on top; naming one forces it on any rig.
TEST(EkfRioConfig, AutoPublishedDefaultsFollowTheRadarCount) {
  Rig one, six;
  one.radars.resize(1);
  six.radars.resize(6);
  const RunConfig tuned = loadRunConfigFromString(
      "estimators:\n  ekf_rio:\n    sigma_b_a: 0.07\n    radar:\n      min_db: 4.5\n", "tuned.yaml");
  EkfRioOptions single = EkfRioOptions(), multi = xRioPublishedOptions();
  for (EkfRioOptions* o : {&single, &multi}) {
    o->sigma_b_a = 0.07;
    o->radar.min_db = 4.5;
  }
  EXPECT_EQ(echo(estimatorSettingsFor(tuned, one).ekf_rio), echo(single));
  EXPECT_EQ(echo(estimatorSettingsFor(tuned, six).ekf_rio), echo(multi));
  EXPECT_EQ(echo(estimatorSettingsFor(RunConfig(), six).ekf_rio), echo(xRioPublishedOptions()));
  EkfRioOptions plain;
  EXPECT_EQ(echo(estimatorSettingsFor(RunConfig(), one).ekf_rio), echo(plain));
  const RunConfig forced =
      loadRunConfigFromString("estimators:\n  ekf_rio:\n    published_defaults: ekf_rio\n", "forced.yaml");
  EXPECT_EQ(echo(estimatorSettingsFor(forced, six).ekf_rio), echo(plain));
  EXPECT_THROW(
      loadRunConfigFromString("estimators:\n  ekf_rio:\n    published_defaults: x-rio\n", "typo.yaml"),
      ConfigError);
  // A band valid on EKF-RIO's +-3 m but not on x-RIO's +-1 m: an error naming x-RIO's defaults,
  // unless EKF-RIO's are named.
  const std::string band = "estimators:\n  ekf_rio:\n    radar:\n      filter_min_z: 1.5\n";
  try {
    (void)loadRunConfigFromString(band, "band.yaml");
    ADD_FAILURE() << "a band empty on x-RIO's defaults was accepted";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("band.yaml: estimators.ekf_rio (on x-RIO's defaults)"));
  }
  EXPECT_NO_THROW(loadRunConfigFromString(band + "    published_defaults: ekf_rio\n", "band_ekf_rio.yaml"));
}

// The published ROS node, replaying this bag, pairs each scan with the newest trigger whose clone
// precedes the scan's arrival: the next trigger, one frame (97.68 ms) late. Paired that way, and
// with the clone taken at an IMU sample as that node takes it, ekf-rio must end where the published
// EKF-RIO ends: 0.142 m (2D) / 0.187 m (3D) / 1.7 deg (issue 4: within 0.05 m in 2D).
TEST(EkfRioSharedBag, PairedAsPublishedEndsWhereThePublishedFilterDoes) {
  MRIO_SKIP_WITHOUT(test::demoBag());
  const test::TempDir tmp("mrio_test_ekf_rio_published_" + std::to_string(::getpid()));
  RunRequest req;
  req.bag = test::demoBag();
  std::ifstream config_file(test::sourceFile("config/ti_mmwave_demo.yaml"));
  std::string config((std::istreambuf_iterator<char>(config_file)), {});
  const std::string field = "    doppler_field: velocity\n";
  ASSERT_NE(config.find(field), std::string::npos);
  config.insert(config.find(field) + field.size(), "    time_offset_s: 0.09768\n");
  req.config = loadRunConfigFromString(config, "ti_mmwave_demo.yaml paired as published");
  req.config.estimator = "ekf-rio";
  req.out_dir = tmp.path().string();
  const RunResult r = runBag(req);
  ASSERT_TRUE(r.ok) << r.error;
  const ClosedLoopError e = closedLoop(readTum(r.trajectory_path));
  std::cout << "ekf-rio paired as published: end error 2D " << e.error_2d << " m, 3D " << e.error_3d
            << " m, yaw " << e.yaw_error_deg << " deg\n";
  // Measured 0.156 m / 0.179 m / -1.64 deg (RANSAC seeds 1-8: 0.145-0.170 m on seven, 0.364 m on
  // one). Cloning exactly at trigger + frame / 2 instead (clone_timing: exact) ends 0.211 m off,
  // outside the band.
  EXPECT_NEAR(e.error_2d, 0.142, 0.05);
  EXPECT_LT(e.error_3d, 0.30);
  EXPECT_NEAR(std::abs(e.yaw_error_deg), 1.7, 0.4);
}

// The shared handheld recording (closed loop of ~24 m, no ground truth).
TEST(EkfRioSharedBag, ClosesTheLoopWithinTheMeasuredBand) {
  MRIO_SKIP_WITHOUT(test::demoBag());
  const test::TempDir tmp("mrio_test_ekf_rio_bag_" + std::to_string(::getpid()));
  RunRequest req;
  req.bag = test::demoBag();
  req.config = loadRunConfig(test::sourceFile("config/ti_mmwave_demo.yaml"));
  req.config.estimator = "ekf-rio";
  req.out_dir = tmp.path().string();
  const RunResult r = runBag(req);
  ASSERT_TRUE(r.ok) << r.error;
  const ClosedLoopError e = closedLoop(readTum(r.trajectory_path));
  std::cout << "ekf-rio closed loop: path " << e.path_length << " m, end error 2D " << e.error_2d << " m, 3D "
            << e.error_3d << " m, yaw " << e.yaw_error_deg << " deg\n";
  EXPECT_NEAR(e.path_length, 23.8, 1.0);
  // Measured 0.071 m (0.042-0.084 m over RANSAC seeds 1-8) with the published defaults of rio
  // 9d57b3c; the published EKF-RIO ends 0.142 m off, because its ROS node pairs each scan with the
  // next trigger on this bag (PairedAsPublished... below). 0.12 m leaves room for seeds and
  // floating point while a frame or sign error ends metres off.
  EXPECT_LT(e.error_2d, 0.12);
  // The vertical drift is the radar's own vertical velocity (dead-reckoning ends 1.32 m, mrio-ekf
  // 1.35 m off in 3D; ekf-rio 1.36 m without the barometer). With the barometer at the published
  // sigma (5 m), offset sigma (0.1 m) and offset noise (1e-6), measured 0.977 m (0.927-0.987 m
  // over seeds 1-12): 1.15 m is above that spread and below the 1.36 m a dropped barometer gives.
  // The published EKF-RIO ends 0.187 m off: see README for what is not closed.
  EXPECT_LT(e.error_3d, 1.15);
  // Measured -3.0 deg; -1.57 deg with the published TI launch file's gyro bias offset
  // (b_0_w_z_deg -0.05), against the published 1.7 deg.
  EXPECT_LT(std::abs(e.yaw_error_deg), 4.0);
  // Every barometer reading after the initial period is an update (51 Hz from ~11 s to ~40 s).
  std::ifstream in(r.summary_path);
  const std::string summary((std::istreambuf_iterator<char>(in)), {});
  const std::string key = "\"ekf_rio/baro_updates\": ";
  const std::size_t at = summary.find(key);
  ASSERT_NE(at, std::string::npos) << summary;
  EXPECT_GT(std::stol(summary.substr(at + key.size())), 1400);
}

TEST(EkfRioSimulated, TracksAShortSixRadarTunnelLoop) {
  const test::TempDir tmp("mrio_sim_e2e_ekf_rio_" + std::to_string(::getpid()));
  sim::SimOptions o;
  o.scenario = "tunnel_loop";
  o.seed = 3;
  o.duration_scale = 0.35;
  o.imu = sim::loadNamedImuProfile("pixhawk");
  o.rig = sim::loadSimRig(sim::findConfigFile("rig_six_radar.yaml"));
  const std::string bag = (tmp.path() / "loop.bag").string();
  sim::writeOutputs(sim::simulate(o), bag);
  CompareRequest req;
  req.bags = {bag};
  req.estimators = {"ekf-rio", "dead-reckoning"};
  req.out_dir = (tmp.path() / "runs").string();
  req.plots = false;
  const std::vector<CompareRow> rows = compareRuns(req);
  ASSERT_EQ(rows.size(), 2u);
  for (const CompareRow& row : rows) {
    ASSERT_TRUE(row.run.ok) << row.estimator << ": " << row.run.error;
    ASSERT_TRUE(row.errors.has_value()) << row.estimator << ": " << row.eval_error;
    std::cout << row.estimator << ": 2D RMSE " << row.errors->rmse_2d << " m, yaw RMSE "
              << row.errors->rmse_yaw_deg << " deg, RTE " << row.errors->rte_pct << " %\n";
    // ekf-rio outputs once per scan, and scans of several radars are often taken at one IMU time:
    // the files still hold one row per time (TUM tools such as evo expect increasing stamps), the
    // same rows in all three.
    const Trajectory traj = readTum(row.run.trajectory_path);
    ASSERT_GT(traj.size(), 100u) << row.estimator;
    for (std::size_t i = 1; i < traj.size(); ++i)
      ASSERT_GT(traj[i].t, traj[i - 1].t)
          << row.estimator << ": row " << i + 1 << " of " << row.run.trajectory_path;
    const std::filesystem::path dir = std::filesystem::path(row.run.trajectory_path).parent_path();
    for (const char* csv : {"velocity.csv", "bias.csv"}) {
      std::ifstream in(dir / csv);
      const auto lines =
          std::count(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>(), '\n');
      EXPECT_EQ(static_cast<std::size_t>(lines), traj.size() + 1)
          << row.estimator << ": " << csv << " (header + rows)";
    }
    EXPECT_EQ(row.run.states, static_cast<std::int64_t>(traj.size())) << row.estimator;
  }
  EXPECT_NEAR(rows[0].errors->gt_path_length, 37.9, 1.0);
  EXPECT_LT(rows[0].errors->rmse_2d, 1.0);
}

}  // namespace
}  // namespace mrio
