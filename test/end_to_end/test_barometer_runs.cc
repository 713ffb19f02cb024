// The barometer end to end: a simulated steep slope seen by the front radar alone (whose vertical
// velocity is its weakest axis), with `mrio sim --baro`'s FluidPressure topic fused or not, through
// the same compare runner a user takes.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "common/temp_dir.h"
#include "mrio/core/trajectory.h"
#include "mrio/core/trajectory_metrics.h"
#include "mrio/pipeline/compare.h"
#include "mrio/sim/sim_io.h"
#include "mrio/sim/simulator.h"

namespace mrio {
namespace {

/// RMS height error with both worlds gravity-aligned and the heights referred to the first pose: no
/// alignment that would rotate a tilted first pose's error into every later height.
double verticalRms(const std::string& est_tum, const std::string& gt_tum) {
  const std::vector<PoseMatch> m = associate(readTum(est_tum), readTum(gt_tum));
  EXPECT_GT(m.size(), 100u);
  if (m.empty()) return 1e9;
  double sum = 0.0;
  for (const PoseMatch& p : m) {
    const double dz = (p.est.p.z() - m.front().est.p.z()) - (p.gt.p.z() - m.front().gt.p.z());
    sum += dz * dz;
  }
  return std::sqrt(sum / static_cast<double>(m.size()));
}

TEST(SimulatedSlope, ABarometerHoldsTheHeightOfBothMrioEstimators) {
  const test::TempDir tmp("mrio_baro_e2e");
  sim::SimOptions o;
  o.scenario = "slope";
  o.seed = 3;
  o.duration_scale = 0.35;  // 60 m up a 12 % grade and back, 139 s
  o.imu = sim::loadNamedImuProfile("pixhawk");
  o.rig = sim::selectRadars(sim::loadSimRig(sim::findConfigFile("rig_six_radar.yaml")), "front");
  o.baro.enabled = true;  // 50 Hz, 0.5 m white noise, 0.005 m/sqrt(s) wander
  const std::string bag = (tmp.path() / "slope.bag").string();
  const sim::SimOutputPaths paths = sim::writeOutputs(sim::simulate(o), bag);

  const auto run = [&](bool baro) {
    CompareRequest req;
    req.bags = {bag};
    req.estimators = {"mrio-ekf", "mrio-window"};
    req.out_dir = (tmp.path() / (baro ? "baro" : "none")).string();
    req.plots = false;
    req.config.input.pressure_topic = baro ? "/baro" : "";
    req.config.estimators.mrio_window.max_solve_time_s = 10.0;  // iterations, not the load, bound it
    // The window as each slot leaves it, where these bounds were measured. With the trail (the
    // default) it gets 0.253 -> 0.028 m vertical but 0.091 -> 0.121 m in 2D, as mrio-batch does on this
    // run (0.091 -> 0.120 m): the whole-run answer trades 3 cm of plan for height here (issue 5's note).
    req.config.estimators.mrio_window.output_lag_s = 0.0;
    // The barometer is for platforms whose height nothing else holds. On a ground robot the
    // non-holonomic constraint (v_b.z = 0) already does, better than this barometer: measured here
    // without the barometer, height RMS mrio-ekf 0.045 m, mrio-window 0.015 m, and with it 0.048 /
    // 0.031 m. So both run without it, as a handheld or legged rig would, on the front radar's poor
    // vertical velocity.
    req.config.estimators.mrio_ekf.nonholonomic.mode = "off";
    req.config.estimators.mrio_window.front_end.nonholonomic.mode = "off";
    return compareRuns(req);
  };
  const std::vector<CompareRow> with = run(true), without = run(false);
  ASSERT_EQ(with.size(), 2u);
  ASSERT_EQ(without.size(), 2u);
  // Measured: mrio-ekf 0.172 -> 0.065 m, mrio-window 0.196 -> 0.032 m; 2D 0.064 -> 0.062 m and
  // 0.076 -> 0.093 m (window before session 13's converged solves: 0.149 -> 0.036, 0.097 -> 0.104). The
  // bounds are ~1.7x the barometer's figures and well under the figures without it; an update of the wrong
  // sign, or one the filter never takes, ends above them.
  const double max_vertical[] = {0.11, 0.065};
  for (std::size_t i = 0; i < 2; ++i) {
    for (const CompareRow* r : {&with[i], &without[i]}) {
      ASSERT_TRUE(r->run.ok) << r->estimator << ": " << r->run.error;
      ASSERT_TRUE(r->errors.has_value()) << r->estimator << ": " << r->eval_error;
    }
    const double v_with = verticalRms(with[i].run.trajectory_path, paths.tum);
    const double v_without = verticalRms(without[i].run.trajectory_path, paths.tum);
    std::cout << with[i].estimator << ": vertical RMS " << v_without << " -> " << v_with
              << " m with the barometer, 2D " << without[i].errors->rmse_2d << " -> "
              << with[i].errors->rmse_2d << " m\n";
    EXPECT_LT(v_with, max_vertical[i]) << with[i].estimator;
    EXPECT_LT(v_with, 0.6 * v_without) << with[i].estimator;
    // The height must not be bought with the plan view: within 2 cm of the run without.
    EXPECT_LT(with[i].errors->rmse_2d, without[i].errors->rmse_2d + 0.02) << with[i].estimator;
    bool noted = false;
    for (const std::string& n : with[i].run.estimator_notes) noted = noted || n.find("barometer: ") == 0;
    EXPECT_TRUE(noted) << with[i].estimator << ": no barometer note in the run summary";
  }
}

}  // namespace
}  // namespace mrio
