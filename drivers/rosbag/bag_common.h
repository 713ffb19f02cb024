#pragma once
// Private helpers shared by the bag inventory, reader and writer (ROS types stay in drivers/rosbag).
#include <ros/time.h>
#include <rosbag/bag.h>
#include <rosbag/message_instance.h>
#include <sensor_msgs/FluidPressure.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/PointCloud2.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "mrio/core/time.h"
#include "mrio/core/types.h"
#include "mrio/drivers/bag_reader.h"
#include "pointcloud_decode.h"

namespace mrio::detail {

inline constexpr const char* kImuType = "sensor_msgs/Imu";
inline constexpr const char* kCloudType = "sensor_msgs/PointCloud2";
inline constexpr const char* kHeaderType = "std_msgs/Header";
inline constexpr const char* kFluidPressureType = "sensor_msgs/FluidPressure";
inline constexpr const char* kPoseStampedType = "geometry_msgs/PoseStamped";
inline constexpr const char* kOdometryType = "nav_msgs/Odometry";
inline constexpr const char* kTfType = "tf2_msgs/TFMessage";
inline constexpr const char* kTfStaticTopic = "/tf_static";
inline constexpr const char* kTfTopic = "/tf";

inline Timestamp fromRosTime(const ros::Time& t) { return fromSecNsec(t.sec, t.nsec); }

/// Throws std::runtime_error for stamps ros::Time cannot hold (negative or beyond 2106).
ros::Time toRosTime(Timestamp t, const std::string& what);

/// Opens `path` for reading; throws std::runtime_error naming the file.
/// rosbag creates and destroys its encryptor plugin through a class loader that is not thread
/// safe: every bag is opened, closed and destroyed under this lock (parallel runs in one process).
std::mutex& bagLifecycleMutex();
struct BagDeleter {
  void operator()(rosbag::Bag* bag) const;
};
using BagPtr = std::unique_ptr<rosbag::Bag, BagDeleter>;
BagPtr openBagForReading(const std::string& path);

/// The std_msgs/Header that starts a message, read from its serialized bytes so that any
/// stamped type works (nullopt when the type has no leading header or the bytes are short).
struct RawHeader {
  std::uint32_t seq = 0;
  Timestamp stamp = 0;
  bool stamp_is_zero = false;
  std::string frame_id;
};
std::optional<RawHeader> readLeadingHeader(const rosbag::MessageInstance& m);

/// Borrows `msg.data`: the buffer lives as long as `msg`.
CloudBuffer cloudBufferOf(const sensor_msgs::PointCloud2& msg);

// Message conversions shared by the bag reader and the live node.
/// The sample of an Imu message (orientation only when the driver set one: a zero quaternion or
/// covariance[0] == -1, REP-145's "unknown", means none); false when a rate or force is not finite.
bool imuSampleOf(const sensor_msgs::Imu& msg, ImuSample* out);
/// The reading of a FluidPressure message; an empty string, else what is wrong with it ("invalid
/// fluid_pressure ... at t=..."): a barometer that reports nonsense is broken, not noisy.
std::string pressureSampleOf(const sensor_msgs::FluidPressure& msg, PressureSample* out);
/// The scan of a PointCloud2 of radar `radar_id` at stamp + the radar's time offset. `where` and
/// `when` name the topic and time in errors; non-finite points are dropped and counted.
RadarScan radarScanOf(const sensor_msgs::PointCloud2& msg, const RadarTopicConfig& radar, int radar_id,
                      const std::string& where, const std::string& when, std::int64_t* nonfinite);

/// The first message on `topic` that has fields or points: drivers publish empty scans with no
/// fields, which say nothing about the layout. The first message when none has any; null when
/// the topic is empty. Throws naming the file and topic when a message does not deserialize as a
/// PointCloud2.
sensor_msgs::PointCloud2::ConstPtr firstCloud(rosbag::Bag& bag, const std::string& path,
                                              const std::string& topic);

}  // namespace mrio::detail
