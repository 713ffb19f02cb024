#pragma once
// Several estimators over several bags, in parallel: the runner behind `mrio compare` and
// `mrio demo`. It never knows which estimators run (they come from the factory by name).
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "mrio/core/trajectory_metrics.h"
#include "mrio/pipeline/bias_truth.h"
#include "mrio/pipeline/run_pipeline.h"

namespace mrio {

struct CompareRequest {
  std::vector<std::string> bags;
  std::vector<std::string> estimators;
  RunConfig config;                         ///< shared by all runs (estimator name overridden per run)
  std::string out_dir;                      ///< runs go to out_dir/<bag folder>/<estimator>/, see bagFolders
  std::string ground_truth_topic = "auto";  ///< "" none, "auto" the bag's only pose topic
  Alignment alignment = Alignment::kOrigin;
  int jobs = 0;  ///< parallel runs; 0: the cores available
  bool plots = true;
  /// How the user names the ground-truth topic, for the error when "auto" finds several pose topics
  /// (used unless the shared config sets input.ground_truth_topic itself).
  std::string ground_truth_option = kGroundTruthOptionConfig;
};

struct CompareRow {
  std::string bag;
  std::string estimator;
  std::string bag_dir;  ///< out_dir/<bag folder>: unique per bag, see bagFolders
  std::string run_dir;  ///< bag_dir/<estimator>
  RunResult run;
  std::optional<TrajectoryErrors> errors;  ///< with ground truth
  std::optional<ClosedLoopError> loop;     ///< always (closed-loop end error)
  /// Against the true biases of a simulated bag (FILE.json or FILE.truth.json), after the first kBiasAfterS.
  std::optional<BiasErrors> bias;
  std::string eval_error;  ///< why errors are missing
  /// Share of the run the estimate covers: with ground truth, of the ground-truth path driven while
  /// sensor data came in (the duration when that path is under kCoveragePathMinM); without, of the
  /// data duration. NaN without states.
  double coverage = std::numeric_limits<double>::quiet_NaN();
  bool coverage_by_path = false;
  double start_offset_s = std::numeric_limits<double>::quiet_NaN();  ///< first state after the data start
};

/// Rows covering less than this share of the run are flagged: their errors are over part of it only.
constexpr double kMinCoverage = 0.9;
/// [m] below this ground-truth path (a rig standing still), coverage is taken by duration.
constexpr double kCoveragePathMinM = 1.0;

struct RunCoverage {
  double fraction = 0.0;        ///< in [0, 1]
  bool by_path = false;         ///< of the ground-truth path, else of the data duration
  double start_offset_s = 0.0;  ///< [s] first state after the data start
};
/// How much of the run [data_start, data_end] the estimate's time span covers: the ground-truth path
/// driven inside both spans over the one driven inside the data span (ground truth before or after the
/// sensor data does not count); by duration without ground truth or when that path is under
/// kCoveragePathMinM. Throws std::invalid_argument for an empty estimate.
RunCoverage coverageOf(const Trajectory& est, const Trajectory& gt, Timestamp data_start, Timestamp data_end);

/// Why the row has no figures or its run failed ("" for a good row): the run's error, else the
/// evaluation's.
std::string rowFailure(const CompareRow& row);

/// One output folder name per bag, in order: the bag's stem, or "<parent folder>_<stem>" for stems
/// that several bags share, with "_2", "_3", ... appended while a name is still taken (the same
/// bag given twice gets two folders).
std::vector<std::string> bagFolders(const std::vector<std::string>& bags);

/// [s] bias errors are taken after the first minute: the start-up convergence is not the figure.
constexpr double kBiasAfterS = 60.0;

std::vector<CompareRow> compareRuns(const CompareRequest& request);
/// One table per bag in the paper's form (2D RMSE, RMSE X, RMSE Y, RMSE yaw) plus 3D ATE, RTE,
/// closed-loop end error, coverage (flagged below kMinCoverage, with a note) and real-time factor;
/// for simulated bags a second table with the bias errors.
std::string formatCompareTables(const std::vector<CompareRow>& rows);
/// Across bags, per estimator (for two or more bags): the mean, median and worst 2D RMSE (the
/// worst named by its bag folder), mean 3D ATE, RTE and bias errors, and the median real-time factor;
/// without ground truth the mean closed-loop end errors instead. Failed rows and rows flagged for low
/// coverage are left out of the figures, counted in the Runs column ("4 of 5") and named in a note.
/// Empty for a single bag.
std::string formatCompareSummary(const std::vector<CompareRow>& rows);
/// One line per row with every figure of the tables (empty fields where a figure is missing) and the
/// row's failure, for spreadsheets and scripts. Throws std::runtime_error naming the file when it
/// cannot be written.
void writeCompareCsv(const std::vector<CompareRow>& rows, const std::string& path);
/// Runs tools/plot_run.py (Debian python3-matplotlib) for each bag; returns the PNG paths written
/// (empty, with a note in `notes`, when Python or matplotlib is missing).
std::vector<std::string> plotComparison(const std::vector<CompareRow>& rows, const std::string& out_dir,
                                        std::vector<std::string>* notes);

}  // namespace mrio
