#include "bag_common.h"

#include <fmt/format.h>
#include <ros/serialization.h>
#include <rosbag/view.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "bag_validate.h"

namespace mrio::detail {
namespace {

// True when the first field of a message definition is a std_msgs/Header.
bool startsWithHeader(const std::string& definition) {
  std::istringstream in(definition);
  std::string line;
  while (std::getline(in, line)) {
    const std::size_t start = line.find_first_not_of(" \t\r");
    if (start == std::string::npos || line[start] == '#') continue;
    std::istringstream fields(line.substr(start));
    std::string type, name;
    fields >> type >> name;
    return (type == "Header" || type == "std_msgs/Header") && !name.empty();
  }
  return false;
}

std::uint32_t readU32(const std::uint8_t* p) {
  // ROS serialization is little-endian.
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}

}  // namespace

ros::Time toRosTime(Timestamp t, const std::string& what) {
  constexpr Timestamp kMax = static_cast<Timestamp>(UINT32_MAX) * 1'000'000'000LL + 999'999'999LL;
  if (t < 0 || t > kMax) {
    throw std::runtime_error(fmt::format("{}: time {} cannot be stored as a ros::Time", what, formatTime(t)));
  }
  return ros::Time(static_cast<std::uint32_t>(t / 1'000'000'000LL),
                   static_cast<std::uint32_t>(t % 1'000'000'000LL));
}

std::mutex& bagLifecycleMutex() {
  static std::mutex m;
  return m;
}

void BagDeleter::operator()(rosbag::Bag* bag) const {
  std::lock_guard<std::mutex> lock(bagLifecycleMutex());
  delete bag;  // NOLINT: owned through BagPtr, destroyed under the lock
}

BagPtr openBagForReading(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error(fmt::format("bag {}: no such file", path));
  if (std::filesystem::is_directory(path, ec)) {
    throw std::runtime_error(fmt::format("bag {}: is a directory, not a ROS 1 bag", path));
  }
  // rosbag reads past its buffers on a damaged file: what it cannot open cleanly is refused first.
  if (const std::string why = diagnoseUnopenableBag(path); !why.empty())
    throw std::runtime_error(fmt::format("bag {}: cannot open as a ROS 1 bag: {}", path, why));
  validateBagStructure(path);
  BagPtr bag;
  std::string error;
  {
    std::lock_guard<std::mutex> lock(bagLifecycleMutex());
    bag.reset(new rosbag::Bag());  // NOLINT: custom deleter takes the lock
    try {
      bag->open(path, rosbag::bagmode::Read);
    } catch (const std::exception& e) {
      error = e.what();
    }
  }  // a failed bag is destroyed below, outside the lock its deleter takes
  if (!error.empty())
    throw std::runtime_error(fmt::format("bag {}: cannot open as a ROS 1 bag: {}", path, error));
  return bag;
}

std::optional<RawHeader> readLeadingHeader(const rosbag::MessageInstance& m) {
  if (m.getDataType() != kHeaderType && !startsWithHeader(m.getMessageDefinition())) return std::nullopt;
  const std::uint32_t size = m.size();
  if (size < 16) return std::nullopt;
  std::vector<std::uint8_t> buf(size);
  ros::serialization::OStream stream(buf.data(), size);
  m.write(stream);
  RawHeader h;
  h.seq = readU32(buf.data());
  const std::uint32_t sec = readU32(buf.data() + 4);
  const std::uint32_t nsec = readU32(buf.data() + 8);
  h.stamp = fromSecNsec(sec, nsec);
  h.stamp_is_zero = sec == 0 && nsec == 0;
  const std::uint32_t len = readU32(buf.data() + 12);
  if (len > size - 16) return std::nullopt;
  h.frame_id.assign(reinterpret_cast<const char*>(buf.data() + 16), len);
  return h;
}

CloudBuffer cloudBufferOf(const sensor_msgs::PointCloud2& msg) {
  CloudBuffer c;
  c.fields.reserve(msg.fields.size());
  for (const auto& f : msg.fields) c.fields.push_back({f.name, f.offset, f.datatype, f.count});
  c.width = msg.width;
  c.height = msg.height;
  c.point_step = msg.point_step;
  c.row_step = msg.row_step;
  c.is_bigendian = msg.is_bigendian != 0;
  c.data = msg.data.data();
  c.size = msg.data.size();
  return c;
}

bool imuSampleOf(const sensor_msgs::Imu& msg, ImuSample* out) {
  ImuSample& s = *out;
  s.t = fromRosTime(msg.header.stamp);
  s.accel_i = {msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z};
  s.gyro_i = {msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z};
  if (!s.accel_i.allFinite() || !s.gyro_i.allFinite()) return false;
  const auto& q = msg.orientation;
  const Eigen::Quaterniond quat(q.w, q.x, q.y, q.z);
  s.has_orientation = std::abs(quat.norm() - 1.0) <= 1e-3 && msg.orientation_covariance[0] != -1.0;
  s.q_wi = s.has_orientation ? quat.normalized() : Eigen::Quaterniond::Identity();
  return true;
}

std::string pressureSampleOf(const sensor_msgs::FluidPressure& msg, PressureSample* out) {
  PressureSample& s = *out;
  s.t = fromRosTime(msg.header.stamp);
  s.pressure_pa = msg.fluid_pressure;
  s.variance_pa2 = msg.variance;
  if (!std::isfinite(s.pressure_pa) || !(s.pressure_pa > 0.0))
    return fmt::format("invalid fluid_pressure {} Pa at t={} (must be finite and > 0)", s.pressure_pa,
                       formatTime(s.t));
  if (!std::isfinite(s.variance_pa2) || s.variance_pa2 < 0.0)
    return fmt::format("invalid variance {} Pa^2 at t={} (must be finite and >= 0)", s.variance_pa2,
                       formatTime(s.t));
  return "";
}

RadarScan radarScanOf(const sensor_msgs::PointCloud2& msg, const RadarTopicConfig& radar, int radar_id,
                      const std::string& where, const std::string& when, std::int64_t* nonfinite) {
  DecodedCloud decoded =
      decodePointCloud(cloudBufferOf(msg), {radar.doppler_field, radar.intensity_field}, where, when);
  if (nonfinite) *nonfinite = decoded.nonfinite;
  RadarScan scan;
  scan.t = fromRosTime(msg.header.stamp) + radar.time_offset;
  scan.radar_id = radar_id;
  scan.points = std::move(decoded.points);
  scan.has_intensity = decoded.has_intensity;
  return scan;
}

sensor_msgs::PointCloud2::ConstPtr firstCloud(rosbag::Bag& bag, const std::string& path,
                                              const std::string& topic) {
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  sensor_msgs::PointCloud2::ConstPtr first;
  for (const rosbag::MessageInstance& m : view) {
    sensor_msgs::PointCloud2::ConstPtr msg;
    try {
      msg = m.instantiate<sensor_msgs::PointCloud2>();
    } catch (const std::exception& e) {
      throw std::runtime_error(
          fmt::format("bag {}: topic {}: cannot deserialize the message at record time {}: {}", path, topic,
                      formatTime(fromRosTime(m.getTime())), e.what()));
    }
    if (!msg) {
      throw std::runtime_error(
          fmt::format("bag {}: topic {}: type {} is not {}", path, topic, m.getDataType(), kCloudType));
    }
    if (!msg->fields.empty() || static_cast<std::uint64_t>(msg->width) * msg->height > 0) return msg;
    if (!first) first = msg;
  }
  return first;
}

}  // namespace mrio::detail
