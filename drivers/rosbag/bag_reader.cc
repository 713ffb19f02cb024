// BagReader: streams a bag in record-time order through a bounded reorder buffer that
// releases messages in header-time order.
#include "mrio/drivers/bag_reader.h"

#include <fmt/format.h>
#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/exception.h>
#include <rosbag/view.h>
#include <sensor_msgs/FluidPressure.h>
#include <sensor_msgs/Imu.h>
#include <std_msgs/Header.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>

#include "bag_common.h"

namespace mrio {
namespace {

using detail::fromRosTime;

// A min-heap on (t, id): equal stamps keep their record order.
struct HeapKey {
  Timestamp t;
  std::uint64_t id;
  bool operator<(const HeapKey& o) const { return t != o.t ? t > o.t : id > o.id; }
};

// One buffered message; a placeholder is a trigger still waiting for its scan.
struct Slot {
  std::optional<BagMessage> msg;
  Timestamp t = 0;        // header time (the trigger stamp for triggered scans)
  Timestamp entered = 0;  // record time at which it entered the buffer
  int radar = -1;
  std::uint32_t seq = 0;
};

struct WaitingScan {
  RadarScan scan;
  Timestamp entered = 0;
};

struct RadarState {
  std::string key;                                          // "radar0"
  std::map<std::uint32_t, std::uint64_t> waiting_triggers;  // seq -> placeholder slot id
  std::map<std::uint32_t, WaitingScan> waiting_scans;       // seq -> scan without trigger yet
};

enum class Role { kImu, kRadar, kTrigger, kGroundTruth, kPressure };
struct Route {
  Role role;
  int radar = -1;
};

}  // namespace

struct BagReader::Impl {
  std::string path;
  BagInputConfig config;
  Timestamp window = 0;
  Timestamp pair_window = 0;
  detail::BagPtr bag;
  std::unique_ptr<rosbag::View> view;
  rosbag::View::iterator it;
  bool exhausted = false;
  Timestamp record_now = std::numeric_limits<Timestamp>::min();

  std::map<std::string, std::vector<Route>> routes;
  std::vector<RadarState> radars;

  std::vector<HeapKey> heap;
  std::map<std::uint64_t, Slot> slots;  // ids grow with record time: begin() entered first
  std::uint64_t next_id = 0;
  std::size_t peak = 0;

  bool any_emitted = false;
  Timestamp first_emitted = 0;
  Timestamp last_emitted = 0;
  RunStats stats;

  std::string where(const std::string& topic) const { return fmt::format("bag {}: topic {}", path, topic); }

  Slot& push(Timestamp t) {
    const std::uint64_t id = next_id++;
    Slot& s = slots[id];
    s.t = t;
    s.entered = record_now;
    heap.push_back({t, id});
    std::push_heap(heap.begin(), heap.end());
    // Peak buffer occupancy, reported so the memory bound is visible in run summaries.
    if (slots.size() > peak) {
      stats.count("reorder_buffer_peak", static_cast<std::int64_t>(slots.size() - peak));
      peak = slots.size();
    }
    return s;
  }
  void push(Timestamp t, BagMessage msg) { push(t).msg = std::move(msg); }

  void pushPlaceholder(Timestamp t, int radar, std::uint32_t seq) {
    const std::uint64_t id = next_id;
    Slot& s = push(t);
    s.radar = radar;
    s.seq = seq;
    RadarState& r = radars[static_cast<std::size_t>(radar)];
    // A repeated seq orphans the older placeholder: it expires as an unpaired trigger.
    r.waiting_triggers[seq] = id;
  }

  HeapKey popTop() {
    std::pop_heap(heap.begin(), heap.end());
    const HeapKey top = heap.back();
    heap.pop_back();
    return top;
  }

  void expireScans(RadarState& r, bool all) {
    for (auto w = r.waiting_scans.begin(); w != r.waiting_scans.end();) {
      if (all || record_now - w->second.entered >= pair_window) {
        stats.count(r.key + "/unpaired_scans");
        w = r.waiting_scans.erase(w);
      } else {
        ++w;
      }
    }
  }

  void onTrigger(int radar, const std_msgs::Header& h) {
    RadarState& r = radars[static_cast<std::size_t>(radar)];
    const Timestamp stamp = fromRosTime(h.stamp) + config.radars[static_cast<std::size_t>(radar)].time_offset;
    auto w = r.waiting_scans.find(h.seq);
    if (w != r.waiting_scans.end()) {
      RadarScan scan = std::move(w->second.scan);
      r.waiting_scans.erase(w);
      scan.t = stamp;
      push(stamp, std::move(scan));
    } else {
      pushPlaceholder(stamp, radar, h.seq);
    }
    expireScans(r, false);
  }

  void onScan(int radar, std::uint32_t seq, RadarScan scan) {
    RadarState& r = radars[static_cast<std::size_t>(radar)];
    auto w = r.waiting_triggers.find(seq);
    if (w != r.waiting_triggers.end()) {
      Slot& s = slots.at(w->second);
      r.waiting_triggers.erase(w);
      scan.t = s.t;
      s.msg = std::move(scan);
    } else {
      auto [old, inserted] = r.waiting_scans.try_emplace(seq);
      if (!inserted) stats.count(r.key + "/unpaired_scans");
      old->second.scan = std::move(scan);
      old->second.entered = record_now;
    }
    expireScans(r, false);
  }

  void readImu(const rosbag::MessageInstance& m) {
    sensor_msgs::Imu::ConstPtr msg = m.instantiate<sensor_msgs::Imu>();
    if (!msg)
      throw std::runtime_error(
          fmt::format("{}: type {} is not {}", where(m.getTopic()), m.getDataType(), detail::kImuType));
    ImuSample s;
    s.t = fromRosTime(msg->header.stamp);
    s.accel_i = {msg->linear_acceleration.x, msg->linear_acceleration.y, msg->linear_acceleration.z};
    s.gyro_i = {msg->angular_velocity.x, msg->angular_velocity.y, msg->angular_velocity.z};
    if (!s.accel_i.allFinite() || !s.gyro_i.allFinite()) {
      stats.count("imu/nonfinite_dropped");
      return;
    }
    const auto& q = msg->orientation;
    const Eigen::Quaterniond quat(q.w, q.x, q.y, q.z);
    // Zero quaternion (no AHRS) or covariance[0] == -1 (REP-145 "unknown") mean no orientation.
    if (std::abs(quat.norm() - 1.0) <= 1e-3 && msg->orientation_covariance[0] != -1.0) {
      s.has_orientation = true;
      s.q_wi = quat.normalized();
    }
    push(s.t, s);
  }

  void readCloud(const rosbag::MessageInstance& m, int radar) {
    sensor_msgs::PointCloud2::ConstPtr msg = m.instantiate<sensor_msgs::PointCloud2>();
    if (!msg)
      throw std::runtime_error(
          fmt::format("{}: type {} is not {}", where(m.getTopic()), m.getDataType(), detail::kCloudType));
    const RadarTopicConfig& rc = config.radars[static_cast<std::size_t>(radar)];
    const bool triggered = !rc.trigger_topic.empty();
    const Timestamp stamp = fromRosTime(msg->header.stamp);
    std::string when = "t=" + formatTime(stamp);
    if (triggered) when += fmt::format(" (seq {}, record time {})", msg->header.seq, formatTime(record_now));
    detail::DecodedCloud decoded = detail::decodePointCloud(
        detail::cloudBufferOf(*msg), {rc.doppler_field, rc.intensity_field}, where(m.getTopic()), when);
    RadarState& r = radars[static_cast<std::size_t>(radar)];
    stats.count(r.key + "/nan_points", decoded.nonfinite);
    RadarScan scan;
    scan.t = stamp + rc.time_offset;  // replaced by the trigger's time when triggered
    scan.radar_id = radar;
    scan.points = std::move(decoded.points);
    if (triggered) {
      onScan(radar, msg->header.seq, std::move(scan));
    } else {
      const Timestamp t = scan.t;
      push(t, std::move(scan));
    }
  }

  void readPressure(const rosbag::MessageInstance& m) {
    sensor_msgs::FluidPressure::ConstPtr msg = m.instantiate<sensor_msgs::FluidPressure>();
    if (!msg)
      throw std::runtime_error(fmt::format("{}: type {} is not {}", where(m.getTopic()), m.getDataType(),
                                           detail::kFluidPressureType));
    PressureSample s;
    s.t = fromRosTime(msg->header.stamp);
    s.pressure_pa = msg->fluid_pressure;
    s.variance_pa2 = msg->variance;
    // A barometer that reports nonsense is broken, not noisy: stop, naming the message.
    if (!std::isfinite(s.pressure_pa) || !(s.pressure_pa > 0.0)) {
      throw std::runtime_error(
          fmt::format("{}: invalid fluid_pressure {} Pa at t={} (must be finite and > 0)",
                      where(m.getTopic()), s.pressure_pa, formatTime(s.t)));
    }
    if (!std::isfinite(s.variance_pa2) || s.variance_pa2 < 0.0) {
      throw std::runtime_error(fmt::format("{}: invalid variance {} Pa^2 at t={} (must be finite and >= 0)",
                                           where(m.getTopic()), s.variance_pa2, formatTime(s.t)));
    }
    push(s.t, s);
  }

  void readGroundTruth(const rosbag::MessageInstance& m) {
    StampedPose pose;
    const geometry_msgs::Pose* p = nullptr;
    geometry_msgs::PoseStamped::ConstPtr ps;
    nav_msgs::Odometry::ConstPtr odom;
    if (m.getDataType() == detail::kOdometryType) {
      odom = m.instantiate<nav_msgs::Odometry>();
      if (odom) {
        pose.t = fromRosTime(odom->header.stamp);
        p = &odom->pose.pose;
      }
    } else {
      ps = m.instantiate<geometry_msgs::PoseStamped>();
      if (ps) {
        pose.t = fromRosTime(ps->header.stamp);
        p = &ps->pose;
      }
    }
    if (!p) {
      throw std::runtime_error(fmt::format("{}: type {} is not {} or {}", where(m.getTopic()),
                                           m.getDataType(), detail::kPoseStampedType, detail::kOdometryType));
    }
    const Eigen::Quaterniond q(p->orientation.w, p->orientation.x, p->orientation.y, p->orientation.z);
    pose.T_wb.p = {p->position.x, p->position.y, p->position.z};
    if (!(q.norm() > 1e-6) || !std::isfinite(q.norm()) || !pose.T_wb.p.allFinite()) {
      throw std::runtime_error(fmt::format("{}: invalid pose (quaternion norm {}) at t={}",
                                           where(m.getTopic()), q.norm(), formatTime(pose.t)));
    }
    pose.T_wb.q = q.normalized();
    push(pose.t, GroundTruthPose{pose});
  }

  // Reads one record; sets `exhausted` at the end of the bag.
  void readOne() {
    if (it == view->end()) {
      exhausted = true;
      return;
    }
    std::string topic;
    try {
      const rosbag::MessageInstance& m = *it;
      topic = m.getTopic();
      record_now = std::max(record_now, fromRosTime(m.getTime()));
      auto r = routes.find(topic);
      if (r != routes.end()) {
        for (const Route& route : r->second) {
          switch (route.role) {
            case Role::kImu:
              readImu(m);
              break;
            case Role::kRadar:
              readCloud(m, route.radar);
              break;
            case Role::kGroundTruth:
              readGroundTruth(m);
              break;
            case Role::kPressure:
              readPressure(m);
              break;
            case Role::kTrigger: {
              std_msgs::Header::ConstPtr h = m.instantiate<std_msgs::Header>();
              if (!h) {
                throw std::runtime_error(
                    fmt::format("{}: type {} is not {}", where(topic), m.getDataType(), detail::kHeaderType));
              }
              onTrigger(route.radar, *h);
              break;
            }
          }
        }
      }
      ++it;
    } catch (const ros::Exception& e) {
      throw std::runtime_error(fmt::format("{}: cannot read the message at record time {}: {}",
                                           topic.empty() ? "bag " + path : where(topic),
                                           formatTime(record_now), e.what()));
    }
  }

  // Counts and accepts a released message; false when it would break header-time order.
  bool emit(const BagMessage& msg) {
    Timestamp t = 0;
    std::string source;
    const auto* scan = std::get_if<RadarScan>(&msg);
    if (const auto* imu = std::get_if<ImuSample>(&msg)) {
      t = imu->t;
      source = "imu";
    } else if (scan) {
      t = scan->t;
      source = radars[static_cast<std::size_t>(scan->radar_id)].key;
    } else if (const auto* pressure = std::get_if<PressureSample>(&msg)) {
      t = pressure->t;
      source = "pressure";
    } else {
      t = std::get<GroundTruthPose>(msg).pose.t;
      source = "ground_truth";
    }
    // Disorder beyond the window: dropping keeps the promised order.
    if (any_emitted && t < last_emitted) {
      stats.count(source + "/late_dropped");
      return false;
    }
    if (scan) {
      stats.count(source + "/scans");
      stats.count(source + "/points", static_cast<std::int64_t>(scan->points.size()));
    } else {
      stats.count(source);
    }
    if (!any_emitted) first_emitted = t;
    any_emitted = true;
    last_emitted = t;
    return true;
  }

  bool next(BagMessage* out) {
    for (;;) {
      if (!heap.empty()) {
        const bool overdue = exhausted || record_now - slots.begin()->second.entered >= window;
        if (overdue) {
          const HeapKey top = heap.front();
          auto s = slots.find(top.id);
          if (!s->second.msg) {
            // A trigger still waiting for its scan holds back everything stamped after it.
            if (exhausted || record_now - s->second.entered >= pair_window) {
              popTop();
              RadarState& r = radars[static_cast<std::size_t>(s->second.radar)];
              auto w = r.waiting_triggers.find(s->second.seq);
              if (w != r.waiting_triggers.end() && w->second == top.id) r.waiting_triggers.erase(w);
              stats.count(r.key + "/unpaired_triggers");
              slots.erase(s);
              continue;
            }
          } else {
            popTop();
            BagMessage msg = std::move(*s->second.msg);
            slots.erase(s);
            if (!emit(msg)) continue;
            *out = std::move(msg);
            return true;
          }
        }
      }
      if (exhausted) {
        for (RadarState& r : radars) expireScans(r, true);
        return false;
      }
      readOne();
    }
  }
};

BagReader::BagReader(const std::string& path, const BagInputConfig& config)
    : impl_(std::make_unique<Impl>()) {
  Impl& im = *impl_;
  im.path = path;
  im.config = config;
  if (!(config.reorder_window_s >= 0.0) || !std::isfinite(config.reorder_window_s)) {
    throw std::runtime_error(
        fmt::format("bag {}: reorder_window_s must be >= 0, got {}", path, config.reorder_window_s));
  }
  if (config.ground_truth_topic == "auto") {
    throw std::runtime_error(
        fmt::format("bag {}: ground_truth_topic 'auto' is not resolved (call resolveInput)", path));
  }
  im.window = fromSeconds(config.reorder_window_s);
  im.pair_window = std::max(im.window, fromSeconds(1.0));
  im.bag = detail::openBagForReading(path);

  std::map<std::string, std::string> types;
  try {
    rosbag::View all(*im.bag);
    for (const rosbag::ConnectionInfo* c : all.getConnections()) types.emplace(c->topic, c->datatype);
  } catch (const ros::Exception& e) {
    throw std::runtime_error(fmt::format("bag {}: cannot read: {}", path, e.what()));
  }
  auto add = [&](const std::string& topic, const std::set<std::string>& allowed, const std::string& role,
                 Route route) {
    auto t = types.find(topic);
    if (t == types.end())
      throw std::runtime_error(fmt::format("bag {}: {} topic {} not found", path, role, topic));
    if (!allowed.count(t->second)) {
      throw std::runtime_error(fmt::format("bag {}: {} topic {} is {}", path, role, topic, t->second));
    }
    im.routes[topic].push_back(route);
  };
  if (!config.imu_topic.empty()) add(config.imu_topic, {detail::kImuType}, "imu", {Role::kImu});
  for (std::size_t i = 0; i < config.radars.size(); ++i) {
    const RadarTopicConfig& rc = config.radars[i];
    RadarState state;
    state.key = fmt::format("radar{}", i);
    im.stats.count(state.key + "/scans", 0);
    im.stats.count(state.key + "/points", 0);
    im.stats.count(state.key + "/nan_points", 0);
    if (!rc.trigger_topic.empty()) {
      im.stats.count(state.key + "/unpaired_scans", 0);
      im.stats.count(state.key + "/unpaired_triggers", 0);
    }
    im.radars.push_back(state);
    add(rc.topic, {detail::kCloudType}, state.key, {Role::kRadar, static_cast<int>(i)});
    if (!rc.trigger_topic.empty()) {
      add(rc.trigger_topic, {detail::kHeaderType}, state.key + " trigger",
          {Role::kTrigger, static_cast<int>(i)});
    }
  }
  if (!config.ground_truth_topic.empty()) {
    add(config.ground_truth_topic, {detail::kPoseStampedType, detail::kOdometryType}, "ground-truth",
        {Role::kGroundTruth});
  }
  if (!config.pressure_topic.empty())
    add(config.pressure_topic, {detail::kFluidPressureType}, "pressure", {Role::kPressure});
  if (!config.imu_topic.empty()) im.stats.count("imu", 0);
  if (!config.pressure_topic.empty()) im.stats.count("pressure", 0);
  if (!config.ground_truth_topic.empty()) im.stats.count("ground_truth", 0);

  std::vector<std::string> topics;
  for (const auto& [topic, r] : im.routes) topics.push_back(topic);
  try {
    im.view = std::make_unique<rosbag::View>(*im.bag, rosbag::TopicQuery(topics));
    im.it = im.view->begin();
  } catch (const ros::Exception& e) {
    throw std::runtime_error(fmt::format("bag {}: cannot read: {}", path, e.what()));
  }
}

BagReader::~BagReader() = default;

bool BagReader::next(BagMessage* message) { return impl_->next(message); }

const RunStats& BagReader::stats() const { return impl_->stats; }

double BagReader::durationSeconds() const {
  return impl_->any_emitted ? toSeconds(impl_->last_emitted - impl_->first_emitted) : 0.0;
}

}  // namespace mrio
