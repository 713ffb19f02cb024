#pragma once
// Writes ROS 1 bags in the conventions real robots produce (simulator output, test fixtures).
#include <memory>
#include <string>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/types.h"

namespace mrio {

/// PointCloud2 layout for written clouds: lets tests exercise other field layouts.
struct CloudLayout {
  std::string doppler_field = "velocity";
  std::string intensity_field = "intensity";  ///< empty: no intensity field
  bool doppler_as_float64 = false;
  std::uint32_t point_step = 32;  ///< >= the packed size; padding is left zero
  bool big_endian = false;        ///< write is_bigendian=true and big-endian floats
};

/// Chunk compression, as `rosbag record --lz4 / --bz2` writes it.
enum class BagCompression { kNone, kLz4, kBz2 };

class BagWriter {
 public:
  explicit BagWriter(const std::string& path,
                     BagCompression compression = BagCompression::kNone);  ///< throws naming the file
  ~BagWriter();
  BagWriter(const BagWriter&) = delete;
  BagWriter& operator=(const BagWriter&) = delete;

  /// sensor_msgs/Imu; writes orientation and covariances when imu.has_orientation.
  void writeImu(const std::string& topic, const std::string& frame_id, const ImuSample& imu,
                std::uint32_t seq = 0);
  /// sensor_msgs/PointCloud2 with fields x, y, z (float32), intensity, Doppler.
  void writeCloud(const std::string& topic, const std::string& frame_id, Timestamp stamp,
                  const std::vector<RadarPoint>& points, const CloudLayout& layout = {},
                  std::uint32_t seq = 0);
  /// sensor_msgs/FluidPressure (barometer): the sample's pressure and variance, written as given.
  void writePressure(const std::string& topic, const std::string& frame_id, const PressureSample& pressure);
  /// std_msgs/Header (trigger topics).
  void writeHeader(const std::string& topic, const std::string& frame_id, Timestamp stamp, std::uint32_t seq);
  /// geometry_msgs/PoseStamped.
  void writePose(const std::string& topic, const std::string& frame_id, Timestamp stamp, const Pose3& T_wb);
  /// nav_msgs/Odometry (pose only, twist zero).
  void writeOdometry(const std::string& topic, const std::string& frame_id, const std::string& child_frame_id,
                     Timestamp stamp, const Pose3& T_wb);
  /// tf2_msgs/TFMessage on /tf_static, latched at `stamp`.
  void writeTfStatic(Timestamp stamp, const std::vector<std::pair<std::string, std::string>>& parent_child,
                     const std::vector<Pose3>& T_parent_child);
  /// tf2_msgs/TFMessage on /tf (not latched), as a tf broadcaster publishes it.
  void writeTf(Timestamp stamp, const std::vector<std::pair<std::string, std::string>>& parent_child,
               const std::vector<Pose3>& T_parent_child);
  /// Record time of a message = its header stamp + `offset` (bags recorded with skewed clocks).
  void setRecordTimeOffset(Timestamp offset) { record_offset_ = offset; }
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Timestamp record_offset_ = 0;
};

}  // namespace mrio
