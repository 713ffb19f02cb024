#pragma once
// One estimator over one bag: the loop shared by `mrio run`, `mrio compare` and `mrio demo`.
#include <string>
#include <vector>

#include "mrio/pipeline/run_config.h"

namespace mrio {

struct RunRequest {
  std::string bag;
  RunConfig config;
  std::string out_dir;
  bool progress = false;  ///< progress bar on stderr
  /// How the user sets the ground-truth topic (named when "auto" finds several), see resolveRun.
  std::string ground_truth_option = kGroundTruthOptionConfig;
};

struct RunResult {
  bool ok = false;
  std::string error;  ///< what went wrong (outputs so far are still written)
  std::string summary_path;
  std::string trajectory_path;
  std::string ground_truth_path;  ///< empty without a ground-truth topic
  double data_duration_s = 0.0;   ///< header-time span of the data
  Timestamp data_start = 0;       ///< first and last sensor message time
  Timestamp data_end = 0;
  double loop_s = 0.0;       ///< processing loop wall time (bag opening excluded)
  double estimator_s = 0.0;  ///< of which inside the estimator
  std::int64_t states = 0;
  std::int64_t scans = 0;
  std::vector<std::string> estimator_notes;  ///< initialisation used, calibration quality, warnings
  std::vector<std::string> input_warnings;   ///< what the reader dropped, IMU gaps
  double realTimeFactor() const { return loop_s > 0.0 ? data_duration_s / loop_s : 0.0; }
  double estimatorRealTimeFactor() const { return estimator_s > 0.0 ? data_duration_s / estimator_s : 0.0; }
};

/// Never throws for bad input: errors land in RunResult::error and in summary.json. A run whose
/// estimator output no state is not ok; its error says what reached the estimator and what the
/// reader dropped.
RunResult runBag(const RunRequest& request);

/// Hands one input message to the estimator (ground truth is not an input: skipped). Shared by
/// `mrio run`, `mrio bench` and the live node.
void addToEstimator(Estimator& estimator, const BagMessage& message);

}  // namespace mrio
