#pragma once
// ROS 1 bag input, no ROS master needed. Messages come out in header-time order, streamed
// through a reorder buffer (the bag is never loaded whole) that measures each topic's record
// delay, so a topic recorded late (radar drivers often are) is waited for, not dropped.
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
  /// Changes in a topic's record delay (record time - header time) the reader absorbs beyond the
  /// delay it measures (the maximum over the topic's last messages); a constant delay needs none.
  double reorder_window_s = 0.5;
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
  /// Parent/child pairs on /tf that /tf_static does not have (either direction): the first
  /// transform of each within the first kTfFallbackSeconds of /tf, assumed static.
  std::vector<StaticTransform> tf_fallback;
  const BagTopicInfo* find(const std::string& topic) const;
};

/// How much of /tf (record time from its first message) inspectBag reads for tf_fallback: bounded
/// so that a long /tf topic does not make inspecting a bag as slow as reading it.
inline constexpr double kTfFallbackSeconds = 10.0;

/// Lists topics, types, counts, first frame_ids, /tf_static and the /tf fallback. Throws naming
/// the file.
BagInventory inspectBag(const std::string& path);

/// Pose of `frame` in `body_frame` by chaining /tf_static edges (either direction); when those do
/// not link the frames, by chaining /tf_static and tf_fallback edges, and then `*from_tf` (when
/// given) is set true.
std::optional<Pose3> lookupStatic(const BagInventory& inventory, const std::string& body_frame,
                                  const std::string& frame, bool* from_tf = nullptr);

/// Why lookupStatic found no link, for error messages (starts with "; "): the body frame or
/// `frame` appears in no transform (then it lists the /tf_static frames and names the body_frame
/// config key), or both appear but in unconnected trees.
std::string unlinkedFrameHint(const BagInventory& inventory, const std::string& body_frame,
                              const std::string& frame);

/// The topics ground-truth discovery (ground_truth_topic "auto") chooses from: every
/// geometry_msgs/PoseStamped or nav_msgs/Odometry topic, in inventory order.
std::vector<std::string> groundTruthCandidates(const BagInventory& inventory);

/// Fills the empty fields of `config` from the bag (zero-config discovery). Throws when
/// discovery is ambiguous or impossible, naming the file and topic. Appends to `notes` one
/// line per thing discovered.
BagInputConfig resolveInput(const BagInventory& inventory, BagInputConfig config,
                            std::vector<std::string>* notes);

struct GroundTruthPose {
  StampedPose pose;
};
using BagMessage = std::variant<ImuSample, RadarScan, GroundTruthPose, PressureSample>;
/// Header time of a message of any kind.
Timestamp messageTime(const BagMessage& message);

/// The reader names a topic in notes() when it dropped more than this fraction as late, and
/// throws once more than kLateDropFailFraction of at least kLateDropFailMin messages are.
inline constexpr double kLateDropWarnFraction = 0.02;
inline constexpr double kLateDropFailFraction = 0.5;
inline constexpr std::int64_t kLateDropFailMin = 20;
/// A topic recorded later than the others is waited for, up to this much (or reorder_window_s if
/// larger) beyond the least delayed topic: the buffer holds that much of the other topics. More
/// is a sensor on another clock, whose messages are then dropped as late (and reported).
inline constexpr double kMaxRecordDelaySpreadSeconds = 300.0;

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
  /// Messages read, dropped (e.g. scan without trigger, late, duplicate) and why.
  const RunStats& stats() const;
  /// Warnings for the run summary so far, one line each: a topic of which more than
  /// kLateDropWarnFraction was dropped as late (naming the topic, the count and the option).
  std::vector<std::string> notes() const;
  /// Header-time span of the sensor data (first and last message), if known.
  double durationSeconds() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mrio
