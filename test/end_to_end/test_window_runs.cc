// mrio-window end to end on simulated six-radar loops (Pixhawk with its cold-tunnel accelerometer
// drift, and VN-100): the smoothed trajectory against ground truth, the estimated accelerometer
// bias against the simulator's true bias and against the front end's, both output files, and the
// offline batch pass; and a long drive with standstills minutes apart, where the first slot's hold on
// the position has to be renewed.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "common/temp_dir.h"
#include "mrio/core/trajectory.h"
#include "mrio/core/trajectory_metrics.h"
#include "mrio/pipeline/bias_truth.h"
#include "mrio/pipeline/compare.h"
#include "mrio/sim/sim_io.h"
#include "mrio/sim/simulator.h"

namespace mrio {
namespace {

/// RMS of |estimated - true| accelerometer bias (body frame) over bias.csv rows after `t_from` s,
/// against the sidecar `mrio sim` wrote beside the bag (what `mrio compare` prints).
double accelBiasRms(const std::string& bias_csv, const std::string& bag, double t_from) {
  std::string error;
  const std::optional<TrueBiasHistory> truth =
      readSimSidecar(std::filesystem::path(bag).replace_extension(".json").string(), &error);
  EXPECT_TRUE(truth.has_value()) << error;
  if (!truth) return 1e9;
  const std::optional<BiasErrors> e = biasErrors(bias_csv, *truth, t_from);
  return e ? e->accel_rms : 1e9;
}

/// The six-radar loop of these tests (seed 3, 65 m), written to dir/loop.bag.
std::string writeLoopBag(const std::filesystem::path& dir, const std::string& imu = "pixhawk") {
  sim::SimOptions o;
  o.scenario = "tunnel_loop";
  o.seed = 3;
  o.duration_scale = 0.6;
  o.imu = sim::loadNamedImuProfile(imu);
  o.rig = sim::loadSimRig(sim::findConfigFile("rig_six_radar.yaml"));
  const std::string bag = (dir / "loop.bag").string();
  sim::writeOutputs(sim::simulate(o), bag);
  return bag;
}

/// The request these tests send through `mrio compare`'s runner: `estimators` on `bag`, runs under
/// dir/runs, no plots.
CompareRequest loopRequest(const std::string& bag, const std::filesystem::path& dir,
                           std::vector<std::string> estimators) {
  CompareRequest req;
  req.bags = {bag};
  req.estimators = std::move(estimators);
  req.out_dir = (dir / "runs").string();
  req.plots = false;
  // Iterations, not the machine's load, bound the solves in tests: with the default 0.02 s cap an
  // ASan build on a loaded 2-core machine took 0.048 -> 0.064 m/s^2 of bias error here.
  req.config.estimators.mrio_window.max_solve_time_s = 10.0;
  return req;
}

/// accelBiasRms of one run's bias.csv (after 40 s).
double runBiasRms(const CompareRow& r, const std::string& bag) {
  return accelBiasRms((std::filesystem::path(r.run_dir) / "bias.csv").string(), bag, 40.0);
}

TEST(SimulatedLoop, MrioWindowStaysNearTheTruthAndWritesBothOutputs) {
  const test::TempDir tmp("mrio_window_e2e");
  const std::filesystem::path& dir = tmp.path();
  const std::string bag = writeLoopBag(dir);
  const std::vector<CompareRow> rows = compareRuns(loopRequest(bag, dir, {"mrio-ekf", "mrio-window"}));
  ASSERT_EQ(rows.size(), 2u);
  std::vector<double> bias_rms;
  for (const CompareRow& r : rows) {
    ASSERT_TRUE(r.run.ok) << r.estimator << ": " << r.run.error;
    ASSERT_TRUE(r.errors.has_value()) << r.estimator << ": " << r.eval_error;
    bias_rms.push_back(runBiasRms(r, bag));
    ASSERT_TRUE(r.bias.has_value()) << r.estimator;  // compare's own figure (after 60 s)
    std::cout << r.estimator << ": 2D RMSE " << r.errors->rmse_2d << " m, 3D ATE " << r.errors->ate_3d
              << " m, RMSE Z " << r.errors->rmse_z << " m, RTE " << r.errors->rte_pct << " %, accel bias RMS "
              << bias_rms.back() << " m/s^2 after 40 s\n";
  }
  const TrajectoryErrors& ekf = *rows[0].errors;
  const TrajectoryErrors& win = *rows[1].errors;
  // Both outputs of the smoother: the smoothed trajectory and the real-time one.
  const std::filesystem::path win_dir = rows[1].run_dir;
  ASSERT_TRUE(std::filesystem::exists(win_dir / "trajectory_realtime.tum"));
  const Trajectory realtime = readTum((win_dir / "trajectory_realtime.tum").string());
  const Trajectory smoothed = readTum((win_dir / "trajectory.tum").string());
  // Every front-end slot becomes a window slot and leaves it smoothed; nothing failed on the way.
  EXPECT_GE(smoothed.size() + 2, realtime.size());
  std::ifstream summary_file(rows[1].run.summary_path);
  const std::string summary((std::istreambuf_iterator<char>(summary_file)), std::istreambuf_iterator<char>());
  EXPECT_NE(summary.find("window/solves"), std::string::npos);
  for (const char* bad :
       {"window/slot_time_mismatch", "window/solves_failed", "window/marginalization_failed"})
    EXPECT_EQ(summary.find(bad), std::string::npos) << bad;
  EXPECT_NEAR(win.gt_path_length, ekf.gt_path_length, 1e-6);
  // Measured (seed 3, 65 m): mrio-window 2D RMSE 0.042 m, 3D ATE 0.048 m, RTE 0.16 %, accel bias
  // RMS 0.019 m/s^2 after 40 s; mrio-ekf 0.037 m, 0.15 m, 0.23 %, 0.033 m/s^2 (window handing slots out
  // as they left it, before the trail: 0.035 / 0.14 / 0.24 %, 0.047; with solves capped at 6
  // iterations, before session 13: 0.035 / 0.18 / 0.28 %, 0.048; before the ground-robot
  // constraint, session 12: 0.057 / 0.18 / 0.35 % and 0.055 / 0.17 / 0.34 %; with the zero-Doppler
  // bin kept as reported, before session 8: 0.035 / 0.029 m 2D, the rest within 0.01; before the window's
  // AHRS weighting and bias-rate state, session 7: 0.034 m, 0.28 m, 0.49 %, 0.024 m/s^2). (Before the
  // window's gauge moved into its prior, session 4: 0.036 m, 0.17 m, 0.34 %; on this short loop the carried
  // anchor costs height, on the 18 full-length runs of the session-4 note it gains 10-25 %.) Bounds ~2.5x the
  // measured ones: a Doppler sign error, a dropped lever arm or a bias left out of the IMU factor each put
  // the trajectory metres off or the bias at its 0.1-0.3 m/s^2 drift.
  EXPECT_LT(win.rmse_2d, 0.10);
  EXPECT_LT(win.ate_3d, 0.35);
  EXPECT_LT(win.rte_pct, 0.9);
  EXPECT_LT(bias_rms[1], 0.06);
}

// Where the window earns its keep: the accelerometer bias. On 20 full-length simulated runs its
// error after the first minute is below the front end's (means over five runs: see the README);
// before the trail this seed's short Pixhawk loop was an exception (0.048 vs 0.033; 0.019 with it),
// so the comparison runs on the VN-100 loop (measured 0.0064 vs 0.031; 0.020 before the trail).
// A window that only echoed the front end gives 1x; one with a broken IMU factor, several x.
TEST(SimulatedLoop, MrioWindowEstimatesTheAccelBiasBetterThanTheFrontEnd) {
  const test::TempDir tmp("mrio_window_bias_e2e");
  const std::filesystem::path& dir = tmp.path();
  const std::string bag = writeLoopBag(dir, "vn100");
  const std::vector<CompareRow> rows = compareRuns(loopRequest(bag, dir, {"mrio-ekf", "mrio-window"}));
  ASSERT_EQ(rows.size(), 2u);
  std::vector<double> bias_rms;
  for (const CompareRow& r : rows) {
    ASSERT_TRUE(r.run.ok) << r.estimator << ": " << r.run.error;
    bias_rms.push_back(runBiasRms(r, bag));
    std::cout << r.estimator << ": accel bias RMS " << bias_rms.back() << " m/s^2 after 40 s\n";
  }
  EXPECT_LT(bias_rms[1], 0.8 * bias_rms[0]);
}

// Two things keep the smoothed output's relative error down; each run here adds one. First, each
// solve also corrects the oldest slot still in the window, after the slots before it were handed
// out; output_blend_s (60 s) keeps that step out of the output and lets it back in slowly. Second,
// the trail (output_lag_s, 120 s) keeps handed-out slots following the later solves. Measured on this
// loop, RTE: 0.29 % as solved, 0.24 % blended, 0.16 % with the trail; 2D 0.037, 0.035, 0.042 m.
// Without the blend (or with its offset of the wrong sign, which doubles the steps) the second run
// stays at or above the first (bound 0.9x); a trail that does not follow (a gain of the wrong sign
// or none) leaves the third where the second is (bound 0.85x). Neither may lose the plan view more
// than a centimetre.
TEST(SimulatedLoop, MrioWindowsContinuousOutputAndTrailLowerTheRelativeError) {
  const test::TempDir tmp("mrio_window_blend_e2e");
  const std::filesystem::path& dir = tmp.path();
  const std::string bag = writeLoopBag(dir);
  struct Variant {
    double blend_s, lag_s;
    const char* name;
  };
  const Variant variants[] = {{0.0, 0.0, "raw"}, {60.0, 0.0, "blend"}, {60.0, 120.0, "trail"}};
  std::vector<TrajectoryErrors> errors;
  for (const Variant& v : variants) {
    CompareRequest req = loopRequest(bag, dir / v.name, {"mrio-window"});
    req.config.estimators.mrio_window.output_blend_s = v.blend_s;
    req.config.estimators.mrio_window.output_lag_s = v.lag_s;
    const std::vector<CompareRow> rows = compareRuns(req);
    ASSERT_EQ(rows.size(), 1u);
    ASSERT_TRUE(rows[0].run.ok) << rows[0].run.error;
    ASSERT_TRUE(rows[0].errors.has_value()) << rows[0].eval_error;
    errors.push_back(*rows[0].errors);
  }
  std::cout << "mrio-window as solved / blended / with the trail: RTE " << errors[0].rte_pct << " / "
            << errors[1].rte_pct << " / " << errors[2].rte_pct << " %, 2D " << errors[0].rmse_2d << " / "
            << errors[1].rmse_2d << " / " << errors[2].rmse_2d << " m\n";
  EXPECT_LT(errors[1].rte_pct, 0.9 * errors[0].rte_pct);
  EXPECT_LT(errors[1].rmse_2d, errors[0].rmse_2d + 0.01);
  EXPECT_LT(errors[2].rte_pct, 0.85 * errors[1].rte_pct);
  EXPECT_LT(errors[2].rmse_2d, errors[1].rmse_2d + 0.01);
}

// mrio-batch: after the run every slot in one problem, initialised from the fixed-lag smoother. The
// same loop; measured: 2D 0.041 m, 3D 0.053 m, RTE 0.17 % (mrio-window 0.042 / 0.048 / 0.16, and as
// slots left its window 0.035 / 0.14 / 0.24; before the
// ground-robot constraint 0.055 / 0.073 / 0.25 and 0.057 / 0.18 / 0.35). Bounds
// ~2.5x those: tighter in 3D than the fixed lag's, as the whole run's height is solved at once; and
// the batch is what trajectory.tum holds (its note and one smoothed state per slot).
TEST(SimulatedLoop, MrioBatchSmoothsTheWholeRun) {
  const test::TempDir tmp("mrio_window_batch_e2e");
  const std::filesystem::path& dir = tmp.path();
  const CompareRequest req = loopRequest(writeLoopBag(dir), dir, {"mrio-batch"});
  const std::vector<CompareRow> rows = compareRuns(req);
  ASSERT_EQ(rows.size(), 1u);
  const CompareRow& r = rows[0];
  ASSERT_TRUE(r.run.ok) << r.run.error;
  EXPECT_EQ(r.estimator, "mrio-batch");
  ASSERT_TRUE(r.errors.has_value()) << r.eval_error;
  std::cout << "mrio-batch: 2D RMSE " << r.errors->rmse_2d << " m, 3D ATE " << r.errors->ate_3d << " m, RTE "
            << r.errors->rte_pct << " %\n";
  std::ifstream summary_file(r.run.summary_path);
  const std::string summary((std::istreambuf_iterator<char>(summary_file)), std::istreambuf_iterator<char>());
  EXPECT_NE(summary.find("batch: every slot in one problem"), std::string::npos);
  EXPECT_NE(summary.find("batch/window/solves"), std::string::npos);
  const Trajectory realtime =
      readTum((std::filesystem::path(r.run_dir) / "trajectory_realtime.tum").string());
  const Trajectory smoothed = readTum((std::filesystem::path(r.run_dir) / "trajectory.tum").string());
  EXPECT_GE(smoothed.size() + 2, realtime.size());
  EXPECT_LT(r.errors->rmse_2d, 0.10);
  EXPECT_LT(r.errors->ate_3d, 0.20);
  EXPECT_LT(r.errors->rte_pct, 0.8);
}

// A 495 m drive (front radar only, Pixhawk) with standstills 5 min apart: after minutes without one
// the run's first slot holds the newest slots' position only to metres (heading uncertainty times
// distance) while the prior knows the gyro bias to 1e-5 rad/s, and the eigenvalue floor took the
// position out of the prior. The solves then had no gauge and turned the heading by 5-15 deg at once
// (measured: 2D RMSE 49 m, RTE 17.6 %, yaw RMSE 12 deg). Re-anchoring the position (PositionAnchor)
// keeps it held: 3.7 m, 0.78 %, 0.9 deg, the front end 2.7 m, 1.90 %, 1.4 deg. The bounds sit
// between: a lost gauge breaks each of them several times over, while the estimate keeps a margin.
TEST(SimulatedLongDrive, MrioWindowKeepsItsGaugeThroughMinutesWithoutAStandstill) {
  const test::TempDir tmp("mrio_long_drive_window_" + std::to_string(::getpid()));
  sim::SimOptions o;
  o.scenario = "long";
  o.seed = 2;
  o.duration_scale = 1.5;
  o.imu = sim::loadNamedImuProfile("pixhawk");
  o.rig = sim::selectRadars(sim::loadSimRig(sim::findConfigFile("rig_six_radar.yaml")), "front");
  const std::string bag = (tmp.path() / "long.bag").string();
  sim::writeOutputs(sim::simulate(o), bag);
  const std::vector<CompareRow> rows = compareRuns(loopRequest(bag, tmp.path(), {"mrio-ekf", "mrio-window"}));
  ASSERT_EQ(rows.size(), 2u);
  for (const CompareRow& r : rows) {
    ASSERT_TRUE(r.run.ok) << r.estimator << ": " << r.run.error;
    ASSERT_TRUE(r.errors.has_value()) << r.estimator << ": " << r.eval_error;
    std::cout << r.estimator << ": 2D RMSE " << r.errors->rmse_2d << " m, RTE " << r.errors->rte_pct
              << " %, yaw RMSE " << r.errors->rmse_yaw_deg << " deg\n";
  }
  const TrajectoryErrors& ekf = *rows[0].errors;
  const TrajectoryErrors& window = *rows[1].errors;
  EXPECT_NEAR(window.gt_path_length, 495.0, 5.0);
  EXPECT_LT(window.rte_pct, 1.2);
  EXPECT_LT(window.rte_pct, ekf.rte_pct);
  EXPECT_LT(window.rmse_yaw_deg, 2.0);
  EXPECT_LT(window.rmse_2d, 2.0 * ekf.rmse_2d);
  std::ifstream summary(std::filesystem::path(rows[1].run_dir) / "summary.json");
  const std::string text((std::istreambuf_iterator<char>(summary)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"window/reanchored\""), std::string::npos) << "the position was never re-anchored";
}

}  // namespace
}  // namespace mrio
