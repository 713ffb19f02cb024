// BagReader: streams a bag in record-time order through a reorder buffer that releases messages
// in header-time order. Each topic's record delay (record time - header time) is measured as it
// goes, so a topic recorded late holds the others back instead of being dropped as late.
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
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <type_traits>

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
  // The previous message's header and a fingerprint of its content, to drop exact duplicates (a
  // message written twice), not distinct messages that share a header (sub-frames, batched IMU).
  bool has_last = false;
  Timestamp last_stamp = 0;
  std::uint32_t last_seq = 0;
  std::uint64_t last_fingerprint = 0;
};

// FNV-1a over bytes, chained from `h`.
std::uint64_t fnv1a(const void* data, std::size_t n, std::uint64_t h = 1469598103934665603ull) {
  const auto* b = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}
template <class... D>
std::uint64_t fingerprintOf(const D&... values) {
  std::uint64_t h = 1469598103934665603ull;
  ((h = fnv1a(&values, sizeof(values), h)), ...);
  return h;
}

// Record delays remembered per topic: their maximum bounds the header times still to come. A
// window of messages (not all of them) so that one badly stamped message is forgotten soon.
constexpr std::size_t kDelayHistory = 32;

struct TopicState {
  std::vector<Route> routes;
  std::uint64_t count = 0;  // messages on the topic in the bag
  std::uint64_t read = 0;
  // False for triggered clouds: their time comes from the trigger topic, whose delay bounds them.
  bool bounds = true;
  std::array<Timestamp, kDelayHistory> delays{};
  std::size_t n_delays = 0;
  std::size_t next_delay = 0;
  Timestamp delay = 0;  // max of `delays`

  bool exhausted() const { return read >= count; }
  void observe(Timestamp d) {
    if (n_delays < kDelayHistory) ++n_delays;
    const Timestamp evicted = delays[next_delay];
    delays[next_delay] = d;
    next_delay = (next_delay + 1) % kDelayHistory;
    if (n_delays == 1 || d >= delay) {
      delay = d;
    } else if (evicted == delay && n_delays == kDelayHistory) {
      delay = *std::max_element(delays.begin(), delays.end());
    }
  }
};

// A source of released messages, for the late-drop report.
struct Source {
  std::string key;          // "imu", "radar0"
  std::string topic;        // the bag topic
  std::string passed;       // the counter of messages passed on ("radar0/scans")
  std::string delay_topic;  // the topic whose record delay orders it (a trigger topic for some)
};

}  // namespace

struct BagReader::Impl {
  std::string path;
  BagInputConfig config;
  Timestamp window = 0;
  Timestamp max_spread = 0;  // of record delays across topics
  Timestamp pair_window = 0;
  detail::BagPtr bag;
  std::unique_ptr<rosbag::View> view;
  rosbag::View::iterator it;
  bool exhausted = false;
  Timestamp record_now = std::numeric_limits<Timestamp>::min();
  Timestamp record_msg = 0;                                // record time of the message being read
  Timestamp safe = std::numeric_limits<Timestamp>::min();  // header time up to which all is read

  std::map<std::string, TopicState> topics;
  std::vector<TopicState*> bounding;  // topics whose delay bounds the header times to come
  TopicState* current = nullptr;      // topic of the message being read
  std::vector<RadarState> radars;
  std::map<std::string, Source> sources;

  std::vector<HeapKey> heap;
  std::map<std::uint64_t, Slot> slots;  // by id (ids grow with record time)
  std::uint64_t next_id = 0;
  std::size_t peak = 0;

  bool any_emitted = false;
  Timestamp first_emitted = 0;
  Timestamp last_emitted = 0;
  RunStats stats;

  std::string where(const std::string& topic) const { return fmt::format("bag {}: topic {}", path, topic); }

  // The message being read will be ordered at header time `t`.
  void observe(Timestamp t) { current->observe(record_msg - t); }

  // True (and counted under `key`) when the header repeats the previous message's of the route.
  bool duplicate(Route& route, const std::string& key, const std_msgs::Header& h, std::uint64_t fingerprint) {
    const Timestamp stamp = fromRosTime(h.stamp);
    // Stamp 0 with seq 0 says nothing about the message: never a duplicate.
    const bool dup = route.has_last && stamp == route.last_stamp && h.seq == route.last_seq &&
                     fingerprint == route.last_fingerprint && !(stamp == 0 && h.seq == 0);
    route.has_last = true;
    route.last_stamp = stamp;
    route.last_seq = h.seq;
    route.last_fingerprint = fingerprint;
    if (dup) stats.count(key + "/duplicates_dropped");
    return dup;
  }

  // The header time up to which every bounding topic has been read: a topic still to come
  // continues at about record_now - its delay, less what the window allows for.
  // A topic whose delay exceeds the least one by more than max_spread (a sensor on another clock)
  // would hold the others back without end: its messages beyond the spread are late instead.
  void updateSafe() {
    Timestamp least = std::numeric_limits<Timestamp>::max();
    Timestamp most = std::numeric_limits<Timestamp>::min();
    for (const TopicState* topic : bounding) {
      if (topic->exhausted()) continue;
      least = std::min(least, topic->delay);
      most = std::max(most, topic->delay);
    }
    safe = least > most ? std::numeric_limits<Timestamp>::max()
                        : record_now - std::min(most, least + max_spread) - window;
  }

  Timestamp leastDelay() const {
    Timestamp least = std::numeric_limits<Timestamp>::max();
    for (const TopicState* topic : bounding) least = std::min(least, topic->delay);
    return least;
  }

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

  void onTrigger(Route& route, const std_msgs::Header& h) {
    const int radar = route.radar;
    RadarState& r = radars[static_cast<std::size_t>(radar)];
    const Timestamp stamp = fromRosTime(h.stamp) + config.radars[static_cast<std::size_t>(radar)].time_offset;
    observe(stamp);
    if (duplicate(route, r.key + "/trigger", h, 0)) return;  // a trigger is its header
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

  void readImu(const rosbag::MessageInstance& m, Route& route) {
    sensor_msgs::Imu::ConstPtr msg = m.instantiate<sensor_msgs::Imu>();
    if (!msg)
      throw std::runtime_error(
          fmt::format("{}: type {} is not {}", where(m.getTopic()), m.getDataType(), detail::kImuType));
    ImuSample s;
    const bool finite = detail::imuSampleOf(*msg, &s);
    observe(s.t);
    const auto& a = msg->linear_acceleration;
    const auto& w = msg->angular_velocity;
    if (duplicate(route, "imu", msg->header, fingerprintOf(a.x, a.y, a.z, w.x, w.y, w.z))) return;
    if (!finite) {
      stats.count("imu/nonfinite_dropped");
      return;
    }
    push(s.t, s);
  }

  void readCloud(const rosbag::MessageInstance& m, Route& route) {
    const int radar = route.radar;
    sensor_msgs::PointCloud2::ConstPtr msg = m.instantiate<sensor_msgs::PointCloud2>();
    if (!msg)
      throw std::runtime_error(
          fmt::format("{}: type {} is not {}", where(m.getTopic()), m.getDataType(), detail::kCloudType));
    const RadarTopicConfig& rc = config.radars[static_cast<std::size_t>(radar)];
    const bool triggered = !rc.trigger_topic.empty();
    const Timestamp stamp = fromRosTime(msg->header.stamp);
    if (!triggered) observe(stamp + rc.time_offset);
    const std::size_t head = std::min<std::size_t>(msg->data.size(), 64);
    const std::uint64_t fingerprint =
        fnv1a(msg->data.data() + msg->data.size() - head, head,
              fnv1a(msg->data.data(), head, fingerprintOf(msg->data.size(), msg->width, msg->height)));
    if (duplicate(route, radars[static_cast<std::size_t>(radar)].key, msg->header, fingerprint)) return;
    std::string when = "t=" + formatTime(stamp);
    if (triggered) when += fmt::format(" (seq {}, record time {})", msg->header.seq, formatTime(record_now));
    RadarState& r = radars[static_cast<std::size_t>(radar)];
    std::int64_t nonfinite = 0;
    RadarScan scan = detail::radarScanOf(*msg, rc, radar, where(m.getTopic()), when, &nonfinite);
    stats.count(r.key + "/nan_points", nonfinite);  // scan.t is replaced by the trigger's time when triggered
    if (triggered) {
      onScan(radar, msg->header.seq, std::move(scan));
    } else {
      const Timestamp t = scan.t;
      push(t, std::move(scan));
    }
  }

  void readPressure(const rosbag::MessageInstance& m, Route& route) {
    sensor_msgs::FluidPressure::ConstPtr msg = m.instantiate<sensor_msgs::FluidPressure>();
    if (!msg)
      throw std::runtime_error(fmt::format("{}: type {} is not {}", where(m.getTopic()), m.getDataType(),
                                           detail::kFluidPressureType));
    PressureSample s;
    const std::string invalid = detail::pressureSampleOf(*msg, &s);
    observe(s.t);
    if (duplicate(route, "pressure", msg->header, fingerprintOf(msg->fluid_pressure, msg->variance))) return;
    if (!invalid.empty()) throw std::runtime_error(where(m.getTopic()) + ": " + invalid);
    push(s.t, s);
  }

  void readGroundTruth(const rosbag::MessageInstance& m, Route& route) {
    StampedPose pose;
    const geometry_msgs::Pose* p = nullptr;
    const std_msgs::Header* header = nullptr;
    geometry_msgs::PoseStamped::ConstPtr ps;
    nav_msgs::Odometry::ConstPtr odom;
    if (m.getDataType() == detail::kOdometryType) {
      odom = m.instantiate<nav_msgs::Odometry>();
      if (odom) {
        header = &odom->header;
        p = &odom->pose.pose;
      }
    } else {
      ps = m.instantiate<geometry_msgs::PoseStamped>();
      if (ps) {
        header = &ps->header;
        p = &ps->pose;
      }
    }
    if (!p) {
      throw std::runtime_error(fmt::format("{}: type {} is not {} or {}", where(m.getTopic()),
                                           m.getDataType(), detail::kPoseStampedType, detail::kOdometryType));
    }
    pose.t = fromRosTime(header->stamp);
    observe(pose.t);
    if (duplicate(route, "ground_truth", *header,
                  fingerprintOf(p->position.x, p->position.y, p->position.z, p->orientation.x,
                                p->orientation.y, p->orientation.z, p->orientation.w)))
      return;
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
      record_msg = fromRosTime(m.getTime());
      record_now = std::max(record_now, record_msg);
      auto r = topics.find(topic);
      if (r != topics.end()) {
        current = &r->second;
        ++current->read;
        for (Route& route : current->routes) {
          switch (route.role) {
            case Role::kImu:
              readImu(m, route);
              break;
            case Role::kRadar:
              readCloud(m, route);
              break;
            case Role::kGroundTruth:
              readGroundTruth(m, route);
              break;
            case Role::kPressure:
              readPressure(m, route);
              break;
            case Role::kTrigger: {
              std_msgs::Header::ConstPtr h = m.instantiate<std_msgs::Header>();
              if (!h) {
                throw std::runtime_error(
                    fmt::format("{}: type {} is not {}", where(topic), m.getDataType(), detail::kHeaderType));
              }
              onTrigger(route, *h);
              break;
            }
          }
        }
      }
      ++it;
      updateSafe();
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
      failIfMostlyLate(sources.at(source));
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

  std::string lateText(const Source& src, std::int64_t dropped, std::int64_t total) const {
    return fmt::format(
        "{}: {} of {} messages ({:.1f}%) were dropped as late ({}/late_dropped): their header stamps "
        "were behind messages already passed on, by more than input.reorder_window_s = {} s allows for "
        "changes in the topic's record delay (record time - header stamp: now {:.3f} s on {}, the least "
        "of the topics read {:.3f} s); raise input.reorder_window_s to keep them",
        where(src.topic), dropped, total, 100.0 * static_cast<double>(dropped) / static_cast<double>(total),
        src.key, config.reorder_window_s, toSeconds(topics.at(src.delay_topic).delay), src.delay_topic,
        toSeconds(leastDelay()));
  }

  // A topic that loses most of its messages makes the run meaningless: stop, saying why.
  void failIfMostlyLate(const Source& src) const {
    // Ground truth and barometer are optional: losing them is a warning (notes()), not a failed run.
    if (src.key == "ground_truth" || src.key == "pressure") return;
    const std::int64_t dropped = stats.counter(src.key + "/late_dropped");
    const std::int64_t total = dropped + stats.counter(src.passed);
    if (dropped >= kLateDropFailMin && static_cast<double>(dropped) > kLateDropFailFraction * total)
      throw std::runtime_error(lateText(src, dropped, total));
  }

  std::vector<std::string> notes() const {
    std::vector<std::string> out;
    for (const auto& [key, src] : sources) {
      const std::int64_t dropped = stats.counter(key + "/late_dropped");
      const std::int64_t total = dropped + stats.counter(src.passed);
      if (dropped > 0 && static_cast<double>(dropped) > kLateDropWarnFraction * total)
        out.push_back("warning: " + lateText(src, dropped, total));
      if (const std::int64_t dups = stats.counter(key + "/duplicates_dropped"); dups > 0)
        out.push_back(
            fmt::format("{}: dropped {} exact duplicate message{} (same header and content as the "
                        "message before)",
                        where(src.topic), dups, dups == 1 ? "" : "s"));
    }
    return out;
  }

  bool next(BagMessage* out) {
    for (;;) {
      if (!heap.empty()) {
        // Released once every topic has been read past its header time (or the bag is done).
        const bool overdue = exhausted || heap.front().t <= safe;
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

Timestamp messageTime(const BagMessage& message) {
  return std::visit(
      [](const auto& m) -> Timestamp {
        if constexpr (std::is_same_v<std::decay_t<decltype(m)>, GroundTruthPose>)
          return m.pose.t;
        else
          return m.t;
      },
      message);
}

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
  im.max_spread = std::max(im.window, fromSeconds(kMaxRecordDelaySpreadSeconds));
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
    im.topics[topic].routes.push_back(route);
  };
  if (!config.imu_topic.empty()) {
    add(config.imu_topic, {detail::kImuType}, "imu", {Role::kImu});
    im.sources["imu"] = {"imu", config.imu_topic, "imu", config.imu_topic};
  }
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
    im.sources[state.key] = {state.key, rc.topic, state.key + "/scans",
                             rc.trigger_topic.empty() ? rc.topic : rc.trigger_topic};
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
    im.sources["ground_truth"] = {"ground_truth", config.ground_truth_topic, "ground_truth",
                                  config.ground_truth_topic};
  }
  if (!config.pressure_topic.empty()) {
    add(config.pressure_topic, {detail::kFluidPressureType}, "pressure", {Role::kPressure});
    im.sources["pressure"] = {"pressure", config.pressure_topic, "pressure", config.pressure_topic};
  }
  if (!config.imu_topic.empty()) im.stats.count("imu", 0);
  if (!config.pressure_topic.empty()) im.stats.count("pressure", 0);
  if (!config.ground_truth_topic.empty()) im.stats.count("ground_truth", 0);

  std::vector<std::string> topics;
  try {
    for (auto& [topic, state] : im.topics) {
      topics.push_back(topic);
      // Triggered clouds (stamp 0) are bounded by their trigger topic.
      state.bounds = std::any_of(state.routes.begin(), state.routes.end(), [&](const Route& r) {
        return r.role != Role::kRadar ||
               config.radars[static_cast<std::size_t>(r.radar)].trigger_topic.empty();
      });
      rosbag::View view(*im.bag, rosbag::TopicQuery(topic));
      state.count = view.size();
      if (!state.bounds) continue;
      im.bounding.push_back(&state);
      // The first message's delay: a topic recorded late holds the others back from the start.
      auto first = view.begin();
      if (first == view.end()) continue;
      const std::optional<detail::RawHeader> h = detail::readLeadingHeader(*first);
      if (!h) continue;
      for (const Route& r : state.routes) {
        const Timestamp offset = r.role == Role::kRadar || r.role == Role::kTrigger
                                     ? config.radars[static_cast<std::size_t>(r.radar)].time_offset
                                     : 0;
        state.observe(fromRosTime(first->getTime()) - (h->stamp + offset));
      }
    }
    im.view = std::make_unique<rosbag::View>(*im.bag, rosbag::TopicQuery(topics));
    im.it = im.view->begin();
  } catch (const ros::Exception& e) {
    throw std::runtime_error(fmt::format("bag {}: cannot read: {}", path, e.what()));
  }
}

BagReader::~BagReader() = default;

bool BagReader::next(BagMessage* message) { return impl_->next(message); }

const RunStats& BagReader::stats() const { return impl_->stats; }

std::vector<std::string> BagReader::notes() const { return impl_->notes(); }

double BagReader::durationSeconds() const {
  return impl_->any_emitted ? toSeconds(impl_->last_emitted - impl_->first_emitted) : 0.0;
}

}  // namespace mrio
