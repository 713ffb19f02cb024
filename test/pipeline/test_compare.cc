// `mrio compare` bookkeeping on hand-made inputs with a known answer: one output folder per bag even
// when bags share a name, how much of the run each row covers (and the table flagging rows that
// cover too little), and which rows count as failed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "common/temp_dir.h"
#include "mrio/pipeline/compare.h"

namespace mrio {
namespace {

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE((haystack).find(needle), std::string::npos) << (haystack)
#define EXPECT_LACKS(haystack, needle) EXPECT_EQ((haystack).find(needle), std::string::npos) << (haystack)

using Strings = std::vector<std::string>;

TEST(CompareFolders, DistinctBagsGetDistinctFolders) {
  EXPECT_EQ(bagFolders({"runs/x.bag", "runs/y.bag"}), (Strings{"x", "y"}));
  // Same stem in two folders: both runs used to go to OUT/x/<estimator> at the same time.
  EXPECT_EQ(bagFolders({"a/x.bag", "b/x.bag"}), (Strings{"a_x", "b_x"}));
  EXPECT_EQ(bagFolders({"a/x.bag", "b/x.bag", "y.bag"}), (Strings{"a_x", "b_x", "y"}));
  // The same bag twice is two runs: two folders.
  EXPECT_EQ(bagFolders({"a/x.bag", "a/../a/x.bag"}), (Strings{"x", "x_2"}));
  // A derived name that another bag's stem already is: the suffix keeps them apart.
  EXPECT_EQ(bagFolders({"a_x.bag", "a/x.bag", "b/x.bag"}), (Strings{"a_x", "a_x_2", "b_x"}));
}

// Straight line along x at 1 m/s, sampled at 10 Hz from t0 to t1 [s]; `moving` false: standing at 0.
Trajectory line(double t0, double t1, bool moving = true) {
  Trajectory out;
  const int n = static_cast<int>(std::lround((t1 - t0) / 0.1));
  for (int i = 0; i <= n; ++i) {
    const double t = t0 + 0.1 * i;
    StampedPose p;
    p.t = fromSeconds(t);
    p.T_wb.p = {moving ? t : 0.0, 0.0, 0.0};
    out.push_back(p);
  }
  return out;
}

TEST(CompareCoverage, ShareOfTheGroundTruthPathInsideTheData) {
  const Trajectory gt = line(0.0, 100.0);
  const Timestamp start = fromSeconds(0.0), end = fromSeconds(100.0);
  // The whole run; bound: one 0.1 s sample of slack from the sampling grid.
  RunCoverage c = coverageOf(line(0.0, 100.0), gt, start, end);
  EXPECT_TRUE(c.by_path);
  EXPECT_NEAR(c.fraction, 1.0, 1e-3);
  EXPECT_NEAR(c.start_offset_s, 0.0, 1e-9);
  // Starting late at 40 s (an estimator waiting for a standstill): 60 of 100 m; one sample of slack.
  c = coverageOf(line(40.0, 100.0), gt, start, end);
  EXPECT_NEAR(c.fraction, 0.6, 2e-3);
  EXPECT_NEAR(c.start_offset_s, 40.0, 1e-6);
  // Ground truth recorded beyond the sensor data (here twice as long) cannot be covered by anyone:
  // it does not count against the row.
  c = coverageOf(line(0.0, 100.0), line(0.0, 200.0), start, end);
  EXPECT_NEAR(c.fraction, 1.0, 1e-3);
}

TEST(CompareCoverage, ByDurationWithoutGroundTruthOrWithoutMotion) {
  const Timestamp start = fromSeconds(0.0), end = fromSeconds(100.0);
  // No ground truth: 25 of 100 s.
  RunCoverage c = coverageOf(line(75.0, 100.0), {}, start, end);
  EXPECT_FALSE(c.by_path);
  EXPECT_NEAR(c.fraction, 0.25, 1e-6);
  // A rig standing still: the path is 0 m (under kCoveragePathMinM), so duration again.
  c = coverageOf(line(50.0, 100.0), line(0.0, 100.0, false), start, end);
  EXPECT_FALSE(c.by_path);
  EXPECT_NEAR(c.fraction, 0.5, 1e-6);
}

CompareRow goodRow(const std::string& estimator, double coverage, double start_offset_s) {
  CompareRow r;
  r.bag = "/bags/x.bag";
  r.bag_dir = "out/x";
  r.estimator = estimator;
  r.run.ok = true;
  r.run.states = 100;
  r.run.trajectory_path = "out/x/" + estimator + "/trajectory.tum";
  r.run.ground_truth_path = "out/x/" + estimator + "/groundtruth.tum";
  r.loop = ClosedLoopError{};
  TrajectoryErrors e;
  e.rmse_2d = 0.15;
  e.gt_path_length = 120.0;
  r.errors = e;
  r.coverage = coverage;
  r.coverage_by_path = true;
  r.start_offset_s = start_offset_s;
  return r;
}

TEST(CompareTable, RowsCoveringPartOfTheRunAreFlagged) {
  std::vector<CompareRow> rows = {goodRow("mrio-ekf", 0.999, 0.0), goodRow("dead-reckoning", 0.52, 116.0)};
  const std::string table = formatCompareTables(rows);
  // The paper's columns come first, coverage after them.
  EXPECT_CONTAINS(
      table,
      "| Method | 2D RMSE [m] | RMSE X [m] | RMSE Y [m] | RMSE Yaw [deg] | 3D ATE [m] | RTE [%] | "
      "Path [m] | Coverage [%] | Real time x |");
  EXPECT_CONTAINS(table, "/bags/x.bag (runs in out/x/)");
  EXPECT_CONTAINS(table, "| 99.9 |");
  EXPECT_CONTAINS(table, "| 52.0 LOW |");
  EXPECT_CONTAINS(table,
                  "LOW coverage: dead-reckoning covers only 52.0 % of the ground-truth path (first state "
                  "116.0 s into the data)");
  EXPECT_LACKS(table, "LOW coverage: mrio-ekf");
  // 0.9 is the threshold: just above it is not flagged.
  rows = {goodRow("mrio-ekf", 0.91, 0.0)};
  EXPECT_LACKS(formatCompareTables(rows), "LOW");
}

TEST(CompareTable, RowsWithoutStatesFailWithTheRunsReason) {
  CompareRow ok = goodRow("mrio-ekf", 1.0, 0.0);
  EXPECT_EQ(rowFailure(ok), "");
  // The run went through but produced nothing: the run's own error names why.
  CompareRow empty;
  empty.bag = "/bags/x.bag";
  empty.bag_dir = "out/x";
  empty.estimator = "ekf-rio";
  empty.run.ok = false;
  empty.run.error = "no states: ekf-rio output nothing";
  EXPECT_EQ(rowFailure(empty), "no states: ekf-rio output nothing");
  // An ok run without a trajectory (an old summary) still fails.
  CompareRow no_loop = empty;
  no_loop.run.ok = true;
  no_loop.run.error.clear();
  EXPECT_EQ(rowFailure(no_loop), "no states");
  // Ground truth written but the evaluation threw: the evaluation's error.
  CompareRow no_eval = goodRow("mrio-window", 1.0, 0.0);
  no_eval.errors.reset();
  no_eval.eval_error = "no estimate pose within 0.05 s of the ground truth";
  EXPECT_EQ(rowFailure(no_eval), no_eval.eval_error);
  const std::string table = formatCompareTables({ok, empty});
  EXPECT_CONTAINS(table, "| ekf-rio | failed: no states: ekf-rio output nothing |");
}

// Row of `estimator` on bag folder out/<bag> with the given 2D RMSE, 3D ATE and RTE.
CompareRow rowOn(const std::string& bag, const std::string& estimator, double rmse_2d, double ate_3d,
                 double rte_pct) {
  CompareRow r = goodRow(estimator, 1.0, 0.0);
  r.bag = "/bags/" + bag + ".bag";
  r.bag_dir = "out/" + bag;
  r.run_dir = r.bag_dir + "/" + estimator;
  r.errors->rmse_2d = rmse_2d;
  r.errors->ate_3d = ate_3d;
  r.errors->rte_pct = rte_pct;
  return r;
}

TEST(CompareSummary, MeansMedianAndWorstOverTheBagsPerEstimator) {
  std::vector<CompareRow> rows = {rowOn("a", "mrio-ekf", 0.1, 0.2, 0.3), rowOn("a", "ekf-rio", 0.5, 1.0, 2.0),
                                  rowOn("b", "mrio-ekf", 0.3, 0.4, 0.5), rowOn("b", "ekf-rio", 0.7, 1.0, 2.0),
                                  rowOn("c", "mrio-ekf", 0.2, 0.6, std::nan(""))};
  rows[0].bias = BiasErrors{0.02, 0.001, 10};
  rows[2].bias = BiasErrors{0.04, 0.003, 10};
  // ekf-rio failed on c: left out of its figures, counted and named.
  CompareRow failed = rowOn("c", "ekf-rio", 0.0, 0.0, 0.0);
  failed.run.ok = false;
  failed.run.error = "diverged at t=12.0";
  failed.errors.reset();
  rows.push_back(failed);
  const std::string table = formatCompareSummary(rows);
  EXPECT_CONTAINS(table, "Over 3 bags");
  // Means 0.2, median 0.2, worst 0.3 on b; RTE over the runs that have one (c's path was too short);
  // bias over the runs with a truth; 2 mrad/s = 0.1146 deg/s.
  EXPECT_CONTAINS(table,
                  "| mrio-ekf | 3 of 3 | 0.200 | 0.200 | 0.300 (b) | 0.400 | 0.40 | 0.0300 | 0.1146 |");
  EXPECT_CONTAINS(table, "| ekf-rio | 2 of 3 | 0.600 | 0.600 | 0.700 (b) | 1.000 | 2.00 | - | - |");
  EXPECT_CONTAINS(table, "left out: ekf-rio on /bags/c.bag: diverged at t=12.0");
  EXPECT_LACKS(table, "left out: mrio-ekf");
  // The estimators stay in the order they were run.
  EXPECT_LT(table.find("| mrio-ekf |"), table.find("| ekf-rio |"));
}

TEST(CompareSummary, LowCoverageRowsAreLeftOutAndOneBagHasNoSummary) {
  std::vector<CompareRow> rows = {rowOn("a", "mrio-ekf", 0.1, 0.2, 0.3),
                                  rowOn("b", "mrio-ekf", 9.0, 9.0, 9.0)};
  rows[1].coverage = 0.5;
  const std::string table = formatCompareSummary(rows);
  EXPECT_CONTAINS(table, "| mrio-ekf | 1 of 2 | 0.100 | 0.100 | 0.100 (a) |");
  EXPECT_CONTAINS(table, "left out: mrio-ekf on /bags/b.bag: covers only 50.0 % of the run");
  EXPECT_EQ(formatCompareSummary({rowOn("a", "mrio-ekf", 0.1, 0.2, 0.3)}), "");
}

TEST(CompareSummary, WithoutGroundTruthTheClosedLoopEndErrors) {
  std::vector<CompareRow> rows;
  for (const auto& [bag, e2d] : {std::pair<std::string, double>{"a", 0.1}, {"b", 0.3}}) {
    CompareRow r = rowOn(bag, "mrio-ekf", 0, 0, 0);
    r.errors.reset();
    r.run.ground_truth_path.clear();
    r.loop->error_2d = e2d;
    r.loop->error_3d = 2 * e2d;
    r.loop->error_pct_2d = 10 * e2d;
    rows.push_back(r);
  }
  const std::string table = formatCompareSummary(rows);
  EXPECT_CONTAINS(table, "| Method | Runs | Mean end 2D [m] |");
  EXPECT_CONTAINS(table, "| mrio-ekf | 2 of 2 | 0.200 | 0.300 (b) | 0.400 | 2.00 |");
}

TEST(CompareCsv, OneLinePerRowAndAnUnwritablePathIsNamed) {
  CompareRow ok = rowOn("a", "mrio-ekf", 0.125, 0.25, 0.5);
  CompareRow failed = rowOn("a", "ekf-rio", 0, 0, 0);
  failed.run.ok = false;
  failed.run.error = "bad \"cloud\" at t=3";
  failed.errors.reset();
  failed.loop.reset();
  const std::string path = test::testFilePath("compare.csv");
  writeCompareCsv({ok, failed}, path);
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0].rfind("bag,estimator,run_dir,ok,rmse_2d_m,", 0), 0u);
  EXPECT_EQ(lines[1].rfind("\"/bags/a.bag\",\"mrio-ekf\",\"out/a/mrio-ekf\",1,0.125,", 0), 0u) << lines[1];
  // Missing figures are empty fields, the reason is quoted with its quotes doubled.
  EXPECT_NE(lines[2].find(",0,,,,,,,,,,,,"), std::string::npos) << lines[2];
  EXPECT_NE(lines[2].find("\"bad \"\"cloud\"\" at t=3\""), std::string::npos) << lines[2];
  // Same number of fields on every line (no comma inside the quoted fields here).
  const auto fields = [](const std::string& l) { return std::count(l.begin(), l.end(), ','); };
  EXPECT_EQ(fields(lines[1]), fields(lines[0]));
  EXPECT_EQ(fields(lines[2]), fields(lines[0]));
  try {
    writeCompareCsv({ok}, "/nonexistent_dir/x/compare.csv");
    FAIL() << "no error for an unwritable path";
  } catch (const std::runtime_error& e) {
    EXPECT_CONTAINS(std::string(e.what()), "/nonexistent_dir/x/compare.csv");
  }
}

}  // namespace
}  // namespace mrio
