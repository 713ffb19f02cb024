#pragma once
// Several estimators over several bags, in parallel: the runner behind `mrio compare` and
// `mrio demo`. It never knows which estimators run (they come from the factory by name).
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
  std::string out_dir;                      ///< runs go to out_dir/<bag stem>/<estimator>/
  std::string ground_truth_topic = "auto";  ///< "" none, "auto" the bag's only pose topic
  Alignment alignment = Alignment::kOrigin;
  int jobs = 0;  ///< parallel runs; 0: the cores available
  bool plots = true;
};

struct CompareRow {
  std::string bag;
  std::string estimator;
  std::string run_dir;
  RunResult run;
  std::optional<TrajectoryErrors> errors;  ///< with ground truth
  std::optional<ClosedLoopError> loop;     ///< always (closed-loop end error)
  /// Against the true biases of an `mrio sim` bag (its FILE.json), after the first kBiasAfterS.
  std::optional<BiasErrors> bias;
  std::string eval_error;  ///< why errors are missing
};

/// [s] bias errors are taken after the first minute: the start-up convergence is not the figure.
constexpr double kBiasAfterS = 60.0;

std::vector<CompareRow> compareRuns(const CompareRequest& request);
/// One table per bag in the paper's form (2D RMSE, RMSE X, RMSE Y, RMSE yaw) plus 3D ATE, RTE,
/// closed-loop end error and real-time factor; for simulated bags a second table with the bias errors.
std::string formatCompareTables(const std::vector<CompareRow>& rows);
/// Runs tools/plot_run.py (Debian python3-matplotlib) for each bag; returns the PNG paths written
/// (empty, with a note in `notes`, when Python or matplotlib is missing).
std::vector<std::string> plotComparison(const std::vector<CompareRow>& rows, const std::string& out_dir,
                                        std::vector<std::string>* notes);

}  // namespace mrio
