// mrio-ekf end to end on short simulated tunnel loops (~38 m, seed 3): both IMU profiles, six radars
// and the front radar alone, through the same bag -> run -> eval path a user takes.
#include <gtest/gtest.h>

#include <filesystem>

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
};

class SimulatedLoop : public ::testing::TestWithParam<Case> {};

TEST_P(SimulatedLoop, MrioEkfTracksTheGroundTruthAndBeatsDeadReckoning) {
  const Case c = GetParam();
  const test::TempDir tmp("mrio_sim_e2e_" + std::string(c.imu) + "_" + c.radars);
  const std::filesystem::path& dir = tmp.path();
  sim::SimOptions o;
  o.scenario = "tunnel_loop";
  o.seed = 3;
  o.duration_scale = 0.35;
  o.imu = sim::loadNamedImuProfile(c.imu);
  o.rig = sim::selectRadars(sim::loadSimRig(sim::findConfigFile("rig_six_radar.yaml")), c.radars);
  const std::string bag = (dir / "loop.bag").string();
  sim::writeOutputs(sim::simulate(o), bag);

  CompareRequest req;
  req.bags = {bag};
  req.estimators = {"mrio-ekf", "dead-reckoning"};
  req.out_dir = (dir / "runs").string();
  req.plots = false;
  const std::vector<CompareRow> rows = compareRuns(req);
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
  // Measured (seed 3): six radars 0.016 m (Pixhawk) / 0.033 m (VN-100), RTE 0.30 / 0.30 %; front radar
  // only 0.18 / 0.20 m, RTE 2.0 / 2.0 % (before the Doppler-bin solve and the standstill gates: 0.064 /
  // 0.051 m six radars, 0.27 / 0.29 m front). The bounds are ~2x those. A Doppler sign error or a radar
  // rotated 90 deg ends metres off; an ignored accelerometer offset of this size (0.05-0.35 m/s^2)
  // integrated over the 0.1 s between radar slots, or a lever arm dropped in the 0.3 rad/s turns,
  // each add several tenths of a metre on this loop.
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
  // z 1.55 % of each 10 m; yardstick 1.75 % with 0.98 and 1.73 %). There the EKF must be better in
  // 3D instead (measured 0.49 m against 0.55 m).
  EXPECT_LT(ekf.rmse_2d, dr.rmse_2d);
  EXPECT_LT(ekf.ate_3d, dr.ate_3d);
  if (std::string(c.radars) == "all") {
    EXPECT_LT(ekf.rte_pct, dr.rte_pct);
  }
  EXPECT_LT(ekf.rmse_yaw_deg, dr.rmse_yaw_deg + 0.1);
}

INSTANTIATE_TEST_SUITE_P(ImuAndRadars, SimulatedLoop,
                         ::testing::Values(Case{"pixhawk", "all", 0.05, 0.6},
                                           Case{"vn100", "all", 0.08, 0.65},
                                           Case{"pixhawk", "front", 0.4, 4.0},
                                           Case{"vn100", "front", 0.45, 4.0}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           return std::string(info.param.imu) + "_" + info.param.radars;
                         });

}  // namespace
}  // namespace mrio
