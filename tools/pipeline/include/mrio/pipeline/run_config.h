#pragma once
// The configuration of one run: bag input, rig, estimator options, map. Loaded strictly from
// YAML (unknown, mistyped or missing keys are errors naming file and key); every field left
// out is discovered from the bag (topics, /tf_static extrinsics) or keeps its default.
#include <optional>
#include <string>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/drivers/bag_reader.h"
#include "mrio/estimators/factory/factory.h"
#include "mrio/estimators/mapping/radar_map.h"

namespace mrio {

struct RadarSetup {
  RadarTopicConfig input;
  std::string name;
  std::string frame_id;               ///< empty: the cloud's frame_id
  std::optional<Pose3> T_br;          ///< empty: from /tf_static
  std::optional<RadarFilter> filter;  ///< empty: RunConfig::radar_filter
  double time_offset_s = 0.0;
};

struct RunConfig {
  std::string source = "(built-in defaults)";  ///< file the config came from
  BagInputConfig input;                        ///< radars filled from `radars` below
  std::string body_frame = "base_link";
  bool body_frame_given = false;   ///< set in the config (else base_link, or the sensors' tree root)
  std::string imu_frame;           ///< empty: the Imu messages' frame_id
  std::optional<Pose3> T_bi;       ///< empty: /tf_static, identity when the IMU frame is the body
  std::vector<RadarSetup> radars;  ///< empty: discovered
  RadarFilter radar_filter;        ///< default filter of radars without their own
  std::string estimator = "mrio-ekf";
  /// ekf_rio.published_defaults is "auto" here: estimatorSettingsFor picks by the rig.
  EstimatorSettings estimators = autoPublishedDefaults();
  /// The config's estimators.ekf_rio keys applied to x-RIO's published defaults instead.
  EkfRioOptions ekf_rio_on_x_rio_defaults = xRioPublishedOptions();
  MapOptions map;

 private:
  static EstimatorSettings autoPublishedDefaults();
};
/// The estimator settings to run on `rig`: ekf-rio's published_defaults resolved ("auto": x-RIO's
/// on more than one radar, EKF-RIO's on one), so ekf_rio.published_defaults is ekf_rio or x_rio.
EstimatorSettings estimatorSettingsFor(const RunConfig& config, const Rig& rig);

/// Throws ConfigError naming the file and key.
RunConfig loadRunConfig(const std::string& path);
RunConfig loadRunConfigFromString(const std::string& yaml, const std::string& name);

/// Resolves topics against the bag and builds the rig. Throws naming the file, topic or frame.
struct ResolvedRun {
  BagInputConfig input;
  std::string body_frame;  ///< the config's, or where base_link is absent, the sensors' tree root
  Rig rig;
  std::vector<std::string> notes;  ///< what was discovered
};
/// How the user names the ground-truth topic, for the error when "auto" finds several.
inline constexpr const char* kGroundTruthOptionConfig =
    "set input.ground_truth_topic in the config to one of them ('' for none)";
/// Also fails when the IMU has no frame_id but /tf_static has an unused IMU-like frame (identity would be
/// a guess), and, when radar discovery finds nothing, lists the cloud topics seen with their fields.
ResolvedRun resolveRun(const RunConfig& config, const BagInventory& inventory,
                       const std::string& ground_truth_option = kGroundTruthOptionConfig);

/// The effective configuration as JSON (echoed into every run summary).
std::string effectiveConfigJson(const RunConfig& config, const ResolvedRun& resolved);

}  // namespace mrio
