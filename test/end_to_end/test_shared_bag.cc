// mrio-ekf on the shared real recording (handheld TI IWR6843AOP + ADIS16448, a closed loop of
// ~24 m, static for the first ~11.4 s and the last ~6.7 s). No ground truth: checked by physics.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/shared_data.h"
#include "mrio/core/trajectory.h"
#include "mrio/core/trajectory_metrics.h"
#include "mrio/pipeline/run_pipeline.h"

namespace mrio {
namespace {

struct VelocityRow {
  double t;
  Eigen::Vector3d v_b;
};

std::vector<VelocityRow> readVelocity(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<VelocityRow> rows;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> v;
    while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
    rows.push_back({v.at(0), Eigen::Vector3d(v.at(1), v.at(2), v.at(3))});
  }
  return rows;
}

class SharedBag : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!std::filesystem::exists(test::demoBag())) return;
    // ctest runs each test in its own process, possibly in parallel: one folder per process.
    out_dir_ =
        (std::filesystem::temp_directory_path() / ("mrio_test_shared_bag_" + std::to_string(::getpid())))
            .string();
    RunRequest req;
    req.bag = test::demoBag();
    req.config = loadRunConfig(test::sourceFile("config/ti_mmwave_demo.yaml"));
    req.out_dir = out_dir_;
    result_ = runBag(req);
  }
  static void TearDownTestSuite() {
    if (out_dir_.empty()) return;  // no shared bag: nothing was written
    std::error_code ec;            // best effort: a folder left behind is not a test failure
    for (const std::string& dir : {out_dir_, out_dir_ + "_window", out_dir_ + "_window_calibrated"})
      std::filesystem::remove_all(dir, ec);
  }
  void SetUp() override { MRIO_SKIP_WITHOUT(test::demoBag()); }
  static std::string out_dir_;
  static RunResult result_;
};
std::string SharedBag::out_dir_;
RunResult SharedBag::result_;

TEST_F(SharedBag, RunsAndWritesEveryOutput) {
  ASSERT_TRUE(result_.ok) << result_.error;
  EXPECT_EQ(result_.scans, 412);
  EXPECT_NEAR(result_.data_duration_s, 40.3, 0.3);
  for (const char* f : {"trajectory.tum", "velocity.csv", "bias.csv", "map.pcd", "summary.json"})
    EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(out_dir_) / f)) << f;
  // One state per radar slot once initialised (the first ~0.4 s are spent detecting standstill).
  EXPECT_GT(result_.states, 395);
}

TEST_F(SharedBag, SpeedIsNearZeroWhileStatic) {
  ASSERT_TRUE(result_.ok) << result_.error;
  const auto rows = readVelocity(out_dir_ + "/velocity.csv");
  ASSERT_FALSE(rows.empty());
  const double t0 = toSeconds(result_.data_start), t1 = toSeconds(result_.data_end);
  std::vector<double> start_speeds, end_speeds;
  for (const auto& r : rows) {
    // Static: first 11 s and last 6 s (the shared README measured 11.4 s and 6.7 s). At the end
    // the rig is still held by hand: the radar itself measures up to 0.015 m/s there. A standstill
    // the filter misses drifts at tenths of m/s within seconds, far above these bounds.
    if (r.t < t0 + 11.0) start_speeds.push_back(r.v_b.norm());
    if (r.t > t1 - 6.0) end_speeds.push_back(r.v_b.norm());
  }
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  ASSERT_GT(start_speeds.size(), 100u);
  ASSERT_GT(end_speeds.size(), 50u);
  EXPECT_LT(*std::max_element(start_speeds.begin(), start_speeds.end()), 0.05);
  EXPECT_LT(*std::max_element(end_speeds.begin(), end_speeds.end()), 0.05);
  EXPECT_LT(median(start_speeds), 0.005);
  EXPECT_LT(median(end_speeds), 0.01);
}

TEST_F(SharedBag, ClosesTheLoop) {
  ASSERT_TRUE(result_.ok) << result_.error;
  const ClosedLoopError e = closedLoop(readTum(out_dir_ + "/trajectory.tum"));
  std::cout << "closed loop: path " << e.path_length << " m, end error 2D " << e.error_2d << " m, 3D "
            << e.error_3d << " m, yaw " << e.yaw_error_deg << " deg\n";
  // The handheld loop is ~24 m (a wrong extrinsic rotation gives 130 m here).
  EXPECT_NEAR(e.path_length, 23.8, 1.0);
  // Issue 2's target is <= 0.10 m (the published EKF-RIO ends 0.142 m off); measured 0.065 m, 0.069 m
  // since session 17's position coupling.
  // A dropped lever arm, a sign error or an ignored bias end metres away.
  EXPECT_LT(e.error_2d, 0.10);
  // Yaw: gyro calibrated at the first standstill; measured -3.0 deg (EKF-RIO 1.7 deg).
  EXPECT_LT(std::abs(e.yaw_error_deg), 4.0);
}

// The config fuses the rig's barometer (51 Hz, 0.93 m per reading): the radar alone reads the
// vertical 0.05-0.07 m/s low while walking and ends 1.34 m below the start; with the barometer,
// measured 0.40 m. 0.7 m is between the two: a barometer dropped, or fused with the wrong sign, fails.
TEST_F(SharedBag, TheBarometerHoldsTheHeight) {
  ASSERT_TRUE(result_.ok) << result_.error;
  const ClosedLoopError e = closedLoop(readTum(out_dir_ + "/trajectory.tum"));
  EXPECT_LT(e.error_3d, 0.7);
  bool noted = false;
  for (const std::string& n : result_.estimator_notes) noted = noted || n.find("barometer: ") == 0;
  EXPECT_TRUE(noted);
}

// Issue 5: the smoother closes the loop closer than its front end. Measured end error 3D: mrio-ekf
// 0.405 m, mrio-window 0.191 m (2D 0.069 and 0.120 m; 0.066 for the EKF before session 17's position
// coupling; the window before the trail 0.189 and 0.117 m). Its height comes
// from the barometer in both; the window also refines the tilt with it. Blending the barometer's height
// corrections out of the output like the others (a bug once, caught by measuring) left it 0.544 m off, above
// the filter.
TEST_F(SharedBag, MrioWindowEndsCloserThanItsFrontEndIn3D) {
  ASSERT_TRUE(result_.ok) << result_.error;
  RunRequest req;
  req.bag = test::demoBag();
  req.config = loadRunConfig(test::sourceFile("config/ti_mmwave_demo.yaml"));
  req.config.estimator = "mrio-window";
  req.config.estimators.mrio_window.max_solve_time_s = 10.0;  // iterations, not the load, bound it
  // The extrinsic as configured: the next test calibrates it.
  req.config.estimators.mrio_window.radar_rotation_sigma = Eigen::Vector3d::Zero();
  req.out_dir = out_dir_ + "_window";
  const RunResult window = runBag(req);
  ASSERT_TRUE(window.ok) << window.error;
  const ClosedLoopError ekf = closedLoop(readTum(out_dir_ + "/trajectory.tum"));
  const ClosedLoopError win = closedLoop(readTum(req.out_dir + "/trajectory.tum"));
  std::cout << "closed loop 3D: mrio-ekf " << ekf.error_3d << " m, mrio-window " << win.error_3d << " m\n";
  EXPECT_LT(win.error_3d, 0.7 * ekf.error_3d);
  EXPECT_LT(win.error_2d, 0.2);
}

// Without the barometer every estimator drifts 1.3 m down over this 24 m walk (5 %): the radar reads
// the climb of a ~3 deg pitch. With the radar's pitch calibrated online (its own y axis, 1 deg start
// prior) the window ends measured 0.065 m off in 2D and 0.065 m in 3D (0.126 / 0.196 m as configured,
// mrio-ekf 0.068 / 0.403 m), the pitch found at ~-5 deg (body roll -3.8, pitch -3.7: the radar is
// mounted at 45 deg yaw). Bounds between the two runs; a calibration that did nothing, or turned the
// wrong way, ends where the configured extrinsic does or further.
TEST_F(SharedBag, MrioWindowCalibratesTheRadarsPitch) {
  RunRequest req;
  req.bag = test::demoBag();
  req.config = loadRunConfig(test::sourceFile("config/ti_mmwave_demo.yaml"));
  req.config.estimator = "mrio-window";
  req.config.estimators.mrio_window.max_solve_time_s = 10.0;
  req.config.estimators.mrio_window.radar_rotation_sigma = Eigen::Vector3d(0.0, 0.0175, 0.0);
  req.out_dir = out_dir_ + "_window_calibrated";
  const RunResult window = runBag(req);
  ASSERT_TRUE(window.ok) << window.error;
  const ClosedLoopError e = closedLoop(readTum(req.out_dir + "/trajectory.tum"));
  std::cout << "closed loop with the pitch calibrated: 2D " << e.error_2d << " m, 3D " << e.error_3d
            << " m\n";
  EXPECT_LT(e.error_2d, 0.095);
  EXPECT_LT(e.error_3d, 0.13);
  bool noted = false;
  for (const std::string& n : window.estimator_notes)
    noted = noted || n.find("window: rotation of radar right after online calibration") == 0;
  EXPECT_TRUE(noted);
}

}  // namespace
}  // namespace mrio
