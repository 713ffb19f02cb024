#pragma once
// ROS 1 bag input, no ROS master needed. Messages come out in header-time order, streamed
// through a bounded reorder buffer (the bag is never loaded whole).
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/stats.h"
#include "mrio/core/trajectory.h"
#include "mrio/core/types.h"

namespace mrio {

struct RadarTopicConfig {
  std::string topic;            ///< sensor_msgs/PointCloud2
  std::string trigger_topic;    ///< optional std_msgs/Header; same seq gives the scan time
  std::string doppler_field;    ///< empty: first of velocity, doppler, v_doppler_mps
  std::string intensity_field;  ///< empty: first of intensity, snr, power (optional field)
  Timestamp time_offset = 0;    ///< added to the stamp (or trigger stamp) before ordering
};

struct BagInputConfig {
  std::string imu_topic;                 ///< empty: the bag's only sensor_msgs/Imu topic
  std::vector<RadarTopicConfig> radars;  ///< empty: every PointCloud2 topic with a Doppler field
  std::string ground_truth_topic;        ///< empty: none; "auto": the only PoseStamped/Odometry topic
  std::string pressure_topic;            ///< sensor_msgs/FluidPressure (barometer); empty: none
  double reorder_window_s = 0.5;         ///< header-vs-record time disorder the reader absorbs
};

struct BagTopicInfo {
  std::string topic;
  std::string datatype;
  std::uint32_t message_count = 0;
  std::string frame_id;  ///< frame_id of the first message (sensor topics only)
};

struct StaticTransform {
  std::string parent;
  std::string child;
  Pose3 T_parent_child;
};

struct BagInventory {
  std::string path;
  std::vector<BagTopicInfo> topics;
  std::vector<StaticTransform> tf_static;
  const BagTopicInfo* find(const std::string& topic) const;
};

/// Lists topics, types, counts, first frame_ids and /tf_static. Throws naming the file.
BagInventory inspectBag(const std::string& path);

/// Pose of `frame` in `body_frame` by chaining /tf_static edges (either direction).
std::optional<Pose3> lookupStatic(const BagInventory& inventory, const std::string& body_frame,
                                  const std::string& frame);

/// Fills the empty fields of `config` from the bag (zero-config discovery). Throws when
/// discovery is ambiguous or impossible, naming the file and topic. Appends to `notes` one
/// line per thing discovered.
BagInputConfig resolveInput(const BagInventory& inventory, BagInputConfig config,
                            std::vector<std::string>* notes);

struct GroundTruthPose {
  StampedPose pose;
};
using BagMessage = std::variant<ImuSample, RadarScan, GroundTruthPose, PressureSample>;

class BagReader {
 public:
  /// `config` must be resolved (topics set). RadarScan::radar_id is the index in config.radars.
  BagReader(const std::string& path, const BagInputConfig& config);
  ~BagReader();
  BagReader(const BagReader&) = delete;
  BagReader& operator=(const BagReader&) = delete;

  /// Next message in header-time order; false at the end. Throws std::runtime_error naming the
  /// file, topic, field or timestamp on malformed messages.
  bool next(BagMessage* message);
  /// Messages read, dropped (e.g. scan without trigger) and why.
  const RunStats& stats() const;
  /// Header-time span of the sensor data (first and last message), if known.
  double durationSeconds() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mrio
