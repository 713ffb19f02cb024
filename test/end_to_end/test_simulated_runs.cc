// mrio-ekf end to end on short simulated tunnel loops (~38 m, seed 3): both IMU profiles, six radars
// and the front radar alone, through the same bag -> run -> eval path a user takes.
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>

#include "common/temp_dir.h"
#include "mrio/core/trajectory_metrics.h"
#include "mrio/pipeline/compare.h"
#include "mrio/sim/sim_io.h"
#include "mrio/sim/simulator.h"

namespace mrio {
namespace {

struct Case {
  const char* imu;
  const char* radars;
  double max_rmse_2d;  ///< [m]
  double max_rte_pct;
  double max_ate_3d;  ///< [m]
};

/// The loop of these tests (seed 3, ~38 m) written to dir/loop.bag, and `estimators` run on it through
/// `mrio compare`'s runner (runs under dir/runs, no plots).
std::vector<CompareRow> runShortLoop(const std::filesystem::path& dir, const char* imu, const char* radars,
                                     bool noise_free, std::vector<std::string> estimators,
                                     const std::function<void(CompareRequest&)>& configure = {}) {
  sim::SimOptions o;
  o.scenario = "tunnel_loop";
  o.seed = 3;
  o.duration_scale = 0.35;
  o.noise_free = noise_free;
  o.imu = sim::loadNamedImuProfile(imu);
  o.rig = sim::selectRadars(sim::loadSimRig(sim::findConfigFile("rig_six_radar.yaml")), radars);
  const std::string bag = (dir / "loop.bag").string();
  sim::writeOutputs(sim::simulate(o), bag);
  CompareRequest req;
  req.bags = {bag};
  req.estimators = std::move(estimators);
  req.out_dir = (dir / "runs").string();
  req.plots = false;
  req.config.estimators.mrio_window.max_solve_time_s = 10.0;  // iterations, not the load, bound it
  if (configure) configure(req);
  return compareRuns(req);
}

class SimulatedLoop : public ::testing::TestWithParam<Case> {};

TEST_P(SimulatedLoop, MrioEkfTracksTheGroundTruthAndBeatsDeadReckoning) {
  const Case c = GetParam();
  const test::TempDir tmp("mrio_sim_e2e_" + std::string(c.imu) + "_" + c.radars);
  const std::filesystem::path& dir = tmp.path();
  const std::vector<CompareRow> rows =
      runShortLoop(dir, c.imu, c.radars, false, {"mrio-ekf", "dead-reckoning"});
  ASSERT_EQ(rows.size(), 2u);
  for (const CompareRow& r : rows) {
    ASSERT_TRUE(r.run.ok) << r.estimator << ": " << r.run.error;
    ASSERT_TRUE(r.errors.has_value()) << r.estimator << ": " << r.eval_error;
    std::cout << c.imu << " / " << c.radars << " / " << r.estimator << ": 2D RMSE " << r.errors->rmse_2d
              << " m, yaw RMSE " << r.errors->rmse_yaw_deg << " deg, RTE " << r.errors->rte_pct << " %, path "
              << r.errors->gt_path_length << " m\n";
  }
  const TrajectoryErrors& ekf = *rows[0].errors;
  const TrajectoryErrors& dr = *rows[1].errors;
  EXPECT_NEAR(ekf.gt_path_length, 37.9, 1.0);
  // Measured (seed 3): six radars 0.019 m (Pixhawk) / 0.026 m (VN-100), RTE 0.34 / 0.33 %; front radar
  // only 0.19 / 0.20 m, RTE 2.0 / 2.0 % (before the Doppler-bin solve and the standstill gates: 0.064 /
  // 0.051 m six radars, 0.27 / 0.29 m front; before the creep test 0.040 / 0.048 m six radars). The bounds
  // are ~2x those. A Doppler sign error or a radar rotated 90 deg ends metres off; an ignored accelerometer
  // offset of this size (0.05-0.35 m/s^2) integrated over the 0.1 s between radar slots, or a lever arm
  // dropped in the 0.3 rad/s turns, each add several tenths of a metre on this loop.
  EXPECT_LT(ekf.rmse_2d, c.max_rmse_2d);
  EXPECT_LT(ekf.rte_pct, c.max_rte_pct);
  EXPECT_LT(ekf.rmse_yaw_deg, 1.0);
  // The EKF must beat the radar + gyro yardstick on the same data in position and relative error.
  // Heading: the yardstick integrates the gyro with the plain mean of each standstill's interior and
  // nothing else, which on this loop is already good to 0.03-0.06 deg; the EKF's velocity updates
  // also move its gyro bias while driving, which measured 0.05-0.10 deg. Within 0.1 deg of it; a
  // dropped lever arm or a sign error in the rate term costs degrees.
  // With the front radar alone both are dominated by its poor vertical velocity; the yardstick's
  // RTE there is lower by cancellation, not by accuracy: its height error follows its own tilt
  // error, which the RTE's start-frame alignment removes (measured: EKF 1.97 % with tilt 0.41 and
  // z 1.55 % of each 10 m; yardstick 1.75 % with 0.98 and 1.73 %).
  // In 3D the yardstick levels on gravity at each settled standstill and is as good as the EKF
  // (six radars: 0.130 / 0.151 m against 0.136 / 0.150 m; front radar 0.41 / 0.43 against 0.50 /
  // 0.50 m), since it stopped levelling on a creeping start's acceleration (0.27 / 0.29 and 0.56 /
  // 0.59 m before); the EKF's tilt follows the simulated AHRS's 0.5 deg wander. So 3D has its own
  // bound, ~1.6x the EKF's measured figure: a tilt or lever-arm error costs more.
  EXPECT_LT(ekf.rmse_2d, dr.rmse_2d);
  EXPECT_LT(ekf.ate_3d, c.max_ate_3d);
  if (std::string(c.radars) == "all") {
    EXPECT_LT(ekf.rte_pct, dr.rte_pct);
  }
  EXPECT_LT(ekf.rmse_yaw_deg, dr.rmse_yaw_deg + 0.1);
}

// The ground-robot constraint (v_b.y = v_b.z = 0, NonHolonomicOptions) takes the radars' sideways
// and vertical velocity noise out of the path, which is most of the error over 10 m segments. Both
// MRIO estimators on the Pixhawk loop, with it (the default: the check passes this robot) and
// without. Measured RTE: mrio-ekf 0.34 -> 0.24 %, mrio-window 0.27 -> 0.16 %; 2D 0.019 -> 0.021 m and
// 0.032 -> 0.020 m (window before the trail: 0.34 -> 0.25 %; before session 13's converged solves and
// continuous output: 0.43 -> 0.34 %). A
// constraint on the wrong axes or never taken leaves the RTE where it was (bound: 0.85x), and it must not
// cost the plan view more than a centimetre.
TEST(SimulatedLoop, TheGroundRobotConstraintLowersTheRelativeError) {
  const test::TempDir tmp("mrio_sim_e2e_nonholonomic");
  const std::vector<std::string> estimators = {"mrio-ekf", "mrio-window"};
  const std::vector<CompareRow> with = runShortLoop(tmp.path() / "with", "pixhawk", "all", false, estimators);
  const std::vector<CompareRow> without =
      runShortLoop(tmp.path() / "without", "pixhawk", "all", false, estimators, [](CompareRequest& req) {
        req.config.estimators.mrio_ekf.nonholonomic.mode = "off";
        req.config.estimators.mrio_window.front_end.nonholonomic.mode = "off";
      });
  ASSERT_EQ(with.size(), 2u);
  ASSERT_EQ(without.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    for (const CompareRow* r : {&with[i], &without[i]}) {
      ASSERT_TRUE(r->run.ok) << r->estimator << ": " << r->run.error;
      ASSERT_TRUE(r->errors.has_value()) << r->estimator << ": " << r->eval_error;
    }
    std::cout << with[i].estimator << ": RTE " << without[i].errors->rte_pct << " -> "
              << with[i].errors->rte_pct << " %, 2D " << without[i].errors->rmse_2d << " -> "
              << with[i].errors->rmse_2d << " m\n";
    EXPECT_LT(with[i].errors->rte_pct, 0.85 * without[i].errors->rte_pct) << with[i].estimator;
    EXPECT_LT(with[i].errors->rmse_2d, without[i].errors->rmse_2d + 0.01) << with[i].estimator;
    bool applied = false;
    for (const std::string& n : with[i].run.estimator_notes)
      applied = applied ||
                (n.find("ground-robot constraint") == 0 && n.find("that axis was off") == std::string::npos);
    EXPECT_TRUE(applied) << with[i].estimator << ": no ground-robot note, or the check refused this robot";
  }
}

// Exact sensors (no noise, bias, quantisation or AHRS error) leave only what the estimators do at
// the standstills. With static clutter removal the radar is blind below a few cm/s, and the start
// and end of a stop are smooth: an estimator that holds zero velocity until the radar sees the robot
// move, or forces it as soon as the radar falls silent, loses what the robot rolls in between.
// Measured on this loop (seed 3, 38 m, stops at the start, at 86-90 s and at the end), 2D RMSE:
// mrio-ekf 0.044 -> 0.011 m and mrio-window 0.033 -> 0.006 m once a creeping start (its specific
// force leaving the standstill's own mean) ends the standstill and a stop counts only once settled;
// before, the creep at each start cost ~4 cm. The bounds are ~2x the new figures and below the old.
TEST(SimulatedExactLoop, EstimatorsLoseNothingAtStartsAndStops) {
  const test::TempDir tmp("mrio_sim_e2e_exact");
  const std::filesystem::path& dir = tmp.path();
  const std::vector<CompareRow> rows = runShortLoop(dir, "pixhawk", "all", true, {"mrio-ekf", "mrio-window"});
  ASSERT_EQ(rows.size(), 2u);
  for (const CompareRow& r : rows) {
    ASSERT_TRUE(r.run.ok) << r.estimator << ": " << r.run.error;
    ASSERT_TRUE(r.errors.has_value()) << r.estimator << ": " << r.eval_error;
    std::cout << "exact sensors / " << r.estimator << ": 2D RMSE " << r.errors->rmse_2d << " m, 3D ATE "
              << r.errors->ate_3d << " m, end " << r.errors->final_error_2d << " m\n";
  }
  EXPECT_LT(rows[0].errors->rmse_2d, 0.025);
  EXPECT_LT(rows[1].errors->rmse_2d, 0.015);
}

INSTANTIATE_TEST_SUITE_P(ImuAndRadars, SimulatedLoop,
                         ::testing::Values(Case{"pixhawk", "all", 0.05, 0.6, 0.22},
                                           Case{"vn100", "all", 0.08, 0.65, 0.24},
                                           Case{"pixhawk", "front", 0.4, 4.0, 0.8},
                                           Case{"vn100", "front", 0.45, 4.0, 0.8}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           return std::string(info.param.imu) + "_" + info.param.radars;
                         });

}  // namespace
}  // namespace mrio
