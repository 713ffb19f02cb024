#include "mrio/drivers/bag_writer.h"

#include <fmt/format.h>
#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/exception.h>
#include <ros/message_traits.h>
#include <rosbag/bag.h>
#include <sensor_msgs/FluidPressure.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Header.h>
#include <tf2_msgs/TFMessage.h>

#include <algorithm>
#include <boost/make_shared.hpp>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "bag_common.h"
#include "pointcloud_decode.h"

namespace mrio {
namespace {

using detail::hostIsBigEndian;
using detail::toRosTime;

template <typename T>
void store(std::uint8_t* p, T value, bool swap) {
  std::uint8_t bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if (swap) {
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
  }
  std::memcpy(p, bytes, sizeof(T));
}

sensor_msgs::PointField field(const std::string& name, std::uint32_t offset, std::uint8_t datatype) {
  sensor_msgs::PointField f;
  f.name = name;
  f.offset = offset;
  f.datatype = datatype;
  f.count = 1;
  return f;
}

geometry_msgs::Pose poseMsg(const Pose3& T) {
  geometry_msgs::Pose p;
  p.position.x = T.p.x();
  p.position.y = T.p.y();
  p.position.z = T.p.z();
  p.orientation.w = T.q.w();
  p.orientation.x = T.q.x();
  p.orientation.y = T.q.y();
  p.orientation.z = T.q.z();
  return p;
}

}  // namespace

struct BagWriter::Impl {
  std::string path;
  detail::BagPtr bag;
  int tf_static_publishers = 0;

  tf2_msgs::TFMessage tfMessage(const char* what, Timestamp stamp,
                                const std::vector<std::pair<std::string, std::string>>& parent_child,
                                const std::vector<Pose3>& T_parent_child) const;

  std_msgs::Header header(const std::string& frame_id, Timestamp stamp, std::uint32_t seq) const {
    std_msgs::Header h;
    h.seq = seq;
    h.stamp = toRosTime(stamp, "bag " + path + ": header stamp");
    h.frame_id = frame_id;
    return h;
  }

  template <typename T>
  void write(const std::string& topic, Timestamp record, const T& msg,
             boost::shared_ptr<ros::M_string> connection_header = {}) {
    // rosbag rejects record times below ros::TIME_MIN (1 ns).
    const ros::Time t = toRosTime(std::max<Timestamp>(record, 1), "bag " + path + ": record time");
    try {
      bag->write(topic, t, msg, connection_header);
    } catch (const ros::Exception& e) {
      throw std::runtime_error(fmt::format("bag {}: topic {}: cannot write: {}", path, topic, e.what()));
    }
  }
};

BagWriter::BagWriter(const std::string& path, BagCompression compression) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  std::string error;
  {
    std::lock_guard<std::mutex> lock(detail::bagLifecycleMutex());
    impl_->bag.reset(new rosbag::Bag());  // NOLINT: BagPtr's deleter takes the lock
    try {
      impl_->bag->open(path, rosbag::bagmode::Write);
      if (compression != BagCompression::kNone)
        impl_->bag->setCompression(compression == BagCompression::kLz4 ? rosbag::compression::LZ4
                                                                       : rosbag::compression::BZ2);
    } catch (const ros::Exception& e) {
      error = e.what();
    }
  }
  if (!error.empty()) {
    impl_->bag.reset();
    throw std::runtime_error(fmt::format("bag {}: cannot open for writing: {}", path, error));
  }
}

BagWriter::~BagWriter() {
  try {
    close();
  } catch (...) {
    // Destructors must not throw; call close() to see errors.
  }
}

void BagWriter::writeImu(const std::string& topic, const std::string& frame_id, const ImuSample& imu,
                         std::uint32_t seq) {
  sensor_msgs::Imu msg;
  msg.header = impl_->header(frame_id, imu.t, seq);
  msg.linear_acceleration.x = imu.accel_i.x();
  msg.linear_acceleration.y = imu.accel_i.y();
  msg.linear_acceleration.z = imu.accel_i.z();
  msg.angular_velocity.x = imu.gyro_i.x();
  msg.angular_velocity.y = imu.gyro_i.y();
  msg.angular_velocity.z = imu.gyro_i.z();
  // Without orientation everything stays zero, as the ADIS16448 driver of the shared bag does.
  if (imu.has_orientation) {
    const Eigen::Quaterniond q = imu.q_wi.normalized();
    msg.orientation.w = q.w();
    msg.orientation.x = q.x();
    msg.orientation.y = q.y();
    msg.orientation.z = q.z();
    for (int i = 0; i < 3; ++i) {
      msg.orientation_covariance[4 * i] = 1e-4;
      msg.angular_velocity_covariance[4 * i] = 1e-6;
      msg.linear_acceleration_covariance[4 * i] = 1e-4;
    }
  }
  impl_->write(topic, imu.t + record_offset_, msg);
}

void BagWriter::writeCloud(const std::string& topic, const std::string& frame_id, Timestamp stamp,
                           const std::vector<RadarPoint>& points, const CloudLayout& layout,
                           std::uint32_t seq) {
  // x, y, z float32 at 0, 4, 8; then intensity (float32), then Doppler (float32 or float64).
  sensor_msgs::PointCloud2 msg;
  msg.header = impl_->header(frame_id, stamp, seq);
  msg.fields = {field("x", 0, sensor_msgs::PointField::FLOAT32),
                field("y", 4, sensor_msgs::PointField::FLOAT32),
                field("z", 8, sensor_msgs::PointField::FLOAT32)};
  std::uint32_t offset = 12;
  const bool has_intensity = !layout.intensity_field.empty();
  const std::uint32_t intensity_offset = offset;
  if (has_intensity) {
    msg.fields.push_back(field(layout.intensity_field, offset, sensor_msgs::PointField::FLOAT32));
    offset += 4;
  }
  const std::uint32_t doppler_offset = offset;
  msg.fields.push_back(
      field(layout.doppler_field, offset,
            layout.doppler_as_float64 ? sensor_msgs::PointField::FLOAT64 : sensor_msgs::PointField::FLOAT32));
  offset += layout.doppler_as_float64 ? 8 : 4;
  if (layout.point_step < offset) {
    throw std::runtime_error(
        fmt::format("bag {}: topic {}: point_step {} is smaller than the {} bytes of a point", impl_->path,
                    topic, layout.point_step, offset));
  }
  msg.height = 1;
  msg.width = static_cast<std::uint32_t>(points.size());
  msg.point_step = layout.point_step;
  msg.row_step = msg.point_step * msg.width;
  msg.is_bigendian = layout.big_endian;
  msg.is_dense = true;
  msg.data.assign(static_cast<std::size_t>(msg.row_step), 0);
  const bool swap = layout.big_endian != hostIsBigEndian();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const RadarPoint& pt = points[i];
    std::uint8_t* p = msg.data.data() + i * msg.point_step;
    store(p + 0, static_cast<float>(pt.p_r.x()), swap);
    store(p + 4, static_cast<float>(pt.p_r.y()), swap);
    store(p + 8, static_cast<float>(pt.p_r.z()), swap);
    if (has_intensity) store(p + intensity_offset, static_cast<float>(pt.intensity), swap);
    if (layout.doppler_as_float64) {
      store(p + doppler_offset, pt.doppler, swap);
    } else {
      store(p + doppler_offset, static_cast<float>(pt.doppler), swap);
    }
    if (!pt.p_r.allFinite() || !std::isfinite(pt.doppler)) msg.is_dense = false;
  }
  impl_->write(topic, stamp + record_offset_, msg);
}

void BagWriter::writePressure(const std::string& topic, const std::string& frame_id,
                              const PressureSample& pressure) {
  sensor_msgs::FluidPressure msg;
  msg.header = impl_->header(frame_id, pressure.t, 0);
  msg.fluid_pressure = pressure.pressure_pa;
  msg.variance = pressure.variance_pa2;
  impl_->write(topic, pressure.t + record_offset_, msg);
}

void BagWriter::writeHeader(const std::string& topic, const std::string& frame_id, Timestamp stamp,
                            std::uint32_t seq) {
  impl_->write(topic, stamp + record_offset_, impl_->header(frame_id, stamp, seq));
}

void BagWriter::writePose(const std::string& topic, const std::string& frame_id, Timestamp stamp,
                          const Pose3& T_wb) {
  geometry_msgs::PoseStamped msg;
  msg.header = impl_->header(frame_id, stamp, 0);
  msg.pose = poseMsg(T_wb);
  impl_->write(topic, stamp + record_offset_, msg);
}

void BagWriter::writeOdometry(const std::string& topic, const std::string& frame_id,
                              const std::string& child_frame_id, Timestamp stamp, const Pose3& T_wb) {
  nav_msgs::Odometry msg;
  msg.header = impl_->header(frame_id, stamp, 0);
  msg.child_frame_id = child_frame_id;
  msg.pose.pose = poseMsg(T_wb);
  impl_->write(topic, stamp + record_offset_, msg);
}

tf2_msgs::TFMessage BagWriter::Impl::tfMessage(
    const char* what, Timestamp stamp, const std::vector<std::pair<std::string, std::string>>& parent_child,
    const std::vector<Pose3>& T_parent_child) const {
  if (parent_child.size() != T_parent_child.size()) {
    throw std::runtime_error(fmt::format("bag {}: {}: {} frame pairs but {} transforms", path, what,
                                         parent_child.size(), T_parent_child.size()));
  }
  tf2_msgs::TFMessage msg;
  for (std::size_t i = 0; i < parent_child.size(); ++i) {
    geometry_msgs::TransformStamped tr;
    tr.header = header(parent_child[i].first, stamp, 0);
    tr.child_frame_id = parent_child[i].second;
    const Pose3& T = T_parent_child[i];
    tr.transform.translation.x = T.p.x();
    tr.transform.translation.y = T.p.y();
    tr.transform.translation.z = T.p.z();
    tr.transform.rotation.w = T.q.w();
    tr.transform.rotation.x = T.q.x();
    tr.transform.rotation.y = T.q.y();
    tr.transform.rotation.z = T.q.z();
    msg.transforms.push_back(tr);
  }
  return msg;
}

void BagWriter::writeTfStatic(Timestamp stamp,
                              const std::vector<std::pair<std::string, std::string>>& parent_child,
                              const std::vector<Pose3>& T_parent_child) {
  const tf2_msgs::TFMessage msg = impl_->tfMessage("writeTfStatic", stamp, parent_child, T_parent_child);
  // Each call is its own latched publisher, as static_transform_publisher nodes are.
  auto connection = boost::make_shared<ros::M_string>();
  (*connection)["type"] = ros::message_traits::datatype(msg);
  (*connection)["md5sum"] = ros::message_traits::md5sum(msg);
  (*connection)["message_definition"] = ros::message_traits::definition(msg);
  (*connection)["callerid"] = fmt::format("/mrio_bag_writer/tf_static_{}", impl_->tf_static_publishers++);
  (*connection)["latching"] = "1";
  impl_->write(detail::kTfStaticTopic, stamp + record_offset_, msg, connection);
}

void BagWriter::writeTf(Timestamp stamp, const std::vector<std::pair<std::string, std::string>>& parent_child,
                        const std::vector<Pose3>& T_parent_child) {
  impl_->write(detail::kTfTopic, stamp + record_offset_,
               impl_->tfMessage("writeTf", stamp, parent_child, T_parent_child));
}

void BagWriter::close() {
  if (!impl_ || !impl_->bag || !impl_->bag->isOpen()) return;
  std::lock_guard<std::mutex> lock(detail::bagLifecycleMutex());
  try {
    impl_->bag->close();
  } catch (const ros::Exception& e) {
    throw std::runtime_error(fmt::format("bag {}: cannot close: {}", impl_->path, e.what()));
  }
}

}  // namespace mrio
