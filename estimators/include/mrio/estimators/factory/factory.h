#pragma once
// Creates estimators by name. Callers (CLI, ROS node, comparison runner) see only Estimator.
#include <memory>
#include <string>
#include <vector>

#include "mrio/core/options_visitor.h"
#include "mrio/core/rig.h"
#include "mrio/estimators/dead_reckoning/radar_gyro_dead_reckoning.h"
#include "mrio/estimators/ekf_rio/ekf_rio.h"
#include "mrio/estimators/estimator.h"
#include "mrio/estimators/mrio_ekf/mrio_ekf.h"
#include "mrio/estimators/window/window_options.h"

namespace mrio {

/// Options of every estimator, one section each in the YAML config.
struct EstimatorSettings {
  MrioEkfOptions mrio_ekf;
  DeadReckoningOptions dead_reckoning;
  EkfRioOptions ekf_rio;
  WindowOptions mrio_window;
};
void visitOptions(OptionsVisitor& v, EstimatorSettings& s);
/// Empty when every estimator's options are valid, else "<section>: what is wrong".
std::string validate(const EstimatorSettings& s);

std::vector<std::string> availableEstimators();
/// False for an estimator that needs the whole recording before its output (mrio-batch). Throws
/// std::invalid_argument for an unknown name, as createEstimator does.
bool estimatorRunsLive(const std::string& name);
/// Throws std::invalid_argument naming the estimator and listing the available ones.
std::unique_ptr<Estimator> createEstimator(const std::string& name, const EstimatorSettings& settings,
                                           const Rig& rig);

}  // namespace mrio
