// inspectBag, lookupStatic and resolveInput: what is in a bag and which topics to read.
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <ros/exception.h>
#include <rosbag/view.h>
#include <tf2_msgs/TFMessage.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>

#include "bag_common.h"
#include "mrio/drivers/bag_reader.h"

namespace mrio {
namespace {

using detail::kCloudType;
using detail::kFluidPressureType;
using detail::kHeaderType;
using detail::kImuType;
using detail::kOdometryType;
using detail::kPoseStampedType;

// tf2 frame ids carry no leading slash; old bags (tf1) often do.
std::string stripSlash(const std::string& frame) {
  return !frame.empty() && frame.front() == '/' ? frame.substr(1) : frame;
}

std::string joinTopics(const std::vector<const BagTopicInfo*>& topics) {
  if (topics.empty()) return "none";
  std::string out;
  for (const BagTopicInfo* t : topics) out += (out.empty() ? "" : ", ") + t->topic;
  return out;
}

std::vector<const BagTopicInfo*> topicsOfType(const BagInventory& inv, const std::set<std::string>& types) {
  std::vector<const BagTopicInfo*> out;
  for (const BagTopicInfo& t : inv.topics) {
    if (types.count(t.datatype)) out.push_back(&t);
  }
  return out;
}

std::string frameText(const std::string& frame) { return frame.empty() ? "no frame_id" : "frame " + frame; }

std::string describe(const BagTopicInfo& t) {
  return fmt::format("{} ({}, {} msgs, {})", t.topic, t.datatype, t.message_count, frameText(t.frame_id));
}

// The topic must exist and have one of `types`; `role` names it in errors ("imu", "radar0").
const BagTopicInfo& requireTopic(const BagInventory& inv, const std::string& topic,
                                 const std::set<std::string>& types, const std::string& role) {
  const BagTopicInfo* info = inv.find(topic);
  std::string expected;
  for (const std::string& t : types) expected += (expected.empty() ? "" : " or ") + t;
  if (info == nullptr) {
    std::vector<const BagTopicInfo*> all;
    for (const BagTopicInfo& t : inv.topics) all.push_back(&t);
    throw std::runtime_error(fmt::format("bag {}: {} topic {} ({}) not found; topics in the bag: {}",
                                         inv.path, role, topic, expected, joinTopics(all)));
  }
  if (!types.count(info->datatype)) {
    throw std::runtime_error(fmt::format("bag {}: {} topic {} is {}, expected {}", inv.path, role, topic,
                                         info->datatype, expected));
  }
  return *info;
}

// The single topic of `types`: throws naming the candidates when there are none or several,
// unless `allow_none`.
const BagTopicInfo* discoverSingle(const BagInventory& inv, const std::set<std::string>& types,
                                   const std::string& role, const std::string& option, bool allow_none) {
  const std::vector<const BagTopicInfo*> candidates = topicsOfType(inv, types);
  std::string type_text;
  for (const std::string& t : types) type_text += (type_text.empty() ? "" : "/") + t;
  if (candidates.size() == 1) return candidates.front();
  if (candidates.empty() && allow_none) return nullptr;
  throw std::runtime_error(fmt::format("bag {}: cannot choose the {} topic: {} {} topics ({}); set {}",
                                       inv.path, role, candidates.size(), type_text, joinTopics(candidates),
                                       option));
}

// The transform of a tf message; nullopt when its quaternion is zero or not finite.
std::optional<StaticTransform> toTransform(const geometry_msgs::TransformStamped& tr) {
  StaticTransform st;
  st.parent = stripSlash(tr.header.frame_id);
  st.child = stripSlash(tr.child_frame_id);
  const auto& q = tr.transform.rotation;
  const auto& p = tr.transform.translation;
  const Eigen::Quaterniond quat(q.w, q.x, q.y, q.z);
  if (!(quat.norm() > 1e-9) || !std::isfinite(quat.norm())) return std::nullopt;
  st.T_parent_child.q = quat.normalized();
  st.T_parent_child.p = {p.x, p.y, p.z};
  return st;
}

bool links(const std::vector<StaticTransform>& edges, const std::string& a, const std::string& b) {
  return std::any_of(edges.begin(), edges.end(), [&](const StaticTransform& e) {
    return (e.parent == a && e.child == b) || (e.parent == b && e.child == a);
  });
}

// The transform of each /tf pair /tf_static lacks, over the first kTfFallbackSeconds of /tf (bags
// whose recorder put the static transforms on /tf, e.g. tf1's static_transform_publisher). A pair
// that moves within that time (odom -> base_link) is no extrinsic and is left out.
void readTfFallback(rosbag::Bag& bag, BagInventory* inv) {
  rosbag::View all(bag, rosbag::TopicQuery(detail::kTfTopic));
  if (all.size() == 0) return;
  const ros::Time begin = all.getBeginTime();
  const ros::Time end = begin + ros::Duration(kTfFallbackSeconds);
  rosbag::View view(bag, rosbag::TopicQuery(detail::kTfTopic), begin, end);
  std::set<std::pair<std::string, std::string>> moving;
  for (const rosbag::MessageInstance& m : view) {
    tf2_msgs::TFMessage::ConstPtr msg = m.instantiate<tf2_msgs::TFMessage>();
    if (!msg) continue;
    for (const auto& tr : msg->transforms) {
      std::optional<StaticTransform> st = toTransform(tr);
      if (!st || st->parent == st->child) continue;  // an invalid one: a later one of the pair may do
      if (links(inv->tf_static, st->parent, st->child)) continue;
      const auto same_pair = [&](const StaticTransform& e) {
        return e.parent == st->parent && e.child == st->child;
      };
      auto known = std::find_if(inv->tf_fallback.begin(), inv->tf_fallback.end(), same_pair);
      if (known == inv->tf_fallback.end()) {
        if (!links(inv->tf_fallback, st->parent, st->child) && !moving.count({st->parent, st->child}))
          inv->tf_fallback.push_back(*st);
        continue;
      }
      // 1 mm or ~0.1 deg apart: the pair moves.
      const Pose3& a = known->T_parent_child;
      const Pose3& b = st->T_parent_child;
      if ((a.p - b.p).norm() > 1e-3 || a.q.angularDistance(b.q) > 2e-3) {
        moving.insert({st->parent, st->child});
        inv->tf_fallback.erase(known);
      }
    }
  }
}

// Breadth-first search over `edges` (each usable both ways: T_child_parent = T_parent_child^-1).
std::optional<Pose3> chain(const std::vector<const std::vector<StaticTransform>*>& edge_sets,
                           const std::string& from, const std::string& to) {
  std::map<std::string, std::vector<std::pair<std::string, Pose3>>> edges;
  for (const std::vector<StaticTransform>* set : edge_sets) {
    for (const StaticTransform& st : *set) {
      edges[st.parent].emplace_back(st.child, st.T_parent_child);
      edges[st.child].emplace_back(st.parent, st.T_parent_child.inverse());
    }
  }
  std::map<std::string, Pose3> T_from;  // T_from[n] = pose of n in `from`
  T_from[from] = Pose3{};
  std::deque<std::string> queue{from};
  while (!queue.empty()) {
    const std::string node = queue.front();
    queue.pop_front();
    const Pose3 T_node = T_from.at(node);
    if (node == to) return T_node;
    for (const auto& [next, T_node_next] : edges[node]) {
      if (T_from.count(next)) continue;
      T_from[next] = T_node * T_node_next;
      queue.push_back(next);
    }
  }
  return std::nullopt;
}

bool hasFrame(const std::vector<StaticTransform>& edges, const std::string& frame) {
  return std::any_of(edges.begin(), edges.end(),
                     [&](const StaticTransform& e) { return e.parent == frame || e.child == frame; });
}

}  // namespace

const BagTopicInfo* BagInventory::find(const std::string& topic) const {
  for (const BagTopicInfo& t : topics) {
    if (t.topic == topic) return &t;
  }
  return nullptr;
}

BagInventory inspectBag(const std::string& path) {
  detail::BagPtr bag = detail::openBagForReading(path);
  BagInventory inv;
  inv.path = path;
  try {
    rosbag::View all(*bag);
    std::map<std::string, std::string> types;  // sorted by topic
    for (const rosbag::ConnectionInfo* c : all.getConnections()) types.emplace(c->topic, c->datatype);
    for (const auto& [topic, type] : types) {
      BagTopicInfo info;
      info.topic = topic;
      info.datatype = type;
      rosbag::View view(*bag, rosbag::TopicQuery(topic));
      info.message_count = view.size();
      auto first = view.begin();
      if (first != view.end()) {
        if (auto header = detail::readLeadingHeader(*first)) info.frame_id = header->frame_id;
      }
      inv.topics.push_back(info);
    }
    auto tf = types.find(detail::kTfStaticTopic);
    if (tf != types.end()) {
      if (tf->second != detail::kTfType) {
        throw std::runtime_error(fmt::format("bag {}: topic {} is {}, expected {}", path,
                                             detail::kTfStaticTopic, tf->second, detail::kTfType));
      }
      // Every latched message (one per publisher), later ones replace repeated edges.
      rosbag::View view(*bag, rosbag::TopicQuery(detail::kTfStaticTopic));
      for (const rosbag::MessageInstance& m : view) {
        tf2_msgs::TFMessage::ConstPtr msg = m.instantiate<tf2_msgs::TFMessage>();
        if (!msg) continue;
        for (const auto& tr : msg->transforms) {
          std::optional<StaticTransform> st = toTransform(tr);
          if (!st) {
            throw std::runtime_error(fmt::format("bag {}: {}: transform {} -> {} has an invalid quaternion",
                                                 path, detail::kTfStaticTopic, stripSlash(tr.header.frame_id),
                                                 stripSlash(tr.child_frame_id)));
          }
          bool replaced = false;
          for (StaticTransform& old : inv.tf_static) {
            if (old.parent == st->parent && old.child == st->child) {
              old = *st;
              replaced = true;
            }
          }
          if (!replaced) inv.tf_static.push_back(*st);
        }
      }
    }
    auto dyn = types.find(detail::kTfTopic);
    if (dyn != types.end() && dyn->second == detail::kTfType) readTfFallback(*bag, &inv);
  } catch (const ros::Exception& e) {
    throw std::runtime_error(fmt::format("bag {}: cannot read: {}", path, e.what()));
  }
  return inv;
}

std::optional<Pose3> lookupStatic(const BagInventory& inventory, const std::string& body_frame,
                                  const std::string& frame, bool* from_tf) {
  const std::string from = stripSlash(body_frame);
  const std::string to = stripSlash(frame);
  if (from_tf) *from_tf = false;
  if (from == to) return Pose3{};
  if (auto T = chain({&inventory.tf_static}, from, to)) return T;
  if (inventory.tf_fallback.empty()) return std::nullopt;
  auto T = chain({&inventory.tf_static, &inventory.tf_fallback}, from, to);
  if (T && from_tf) *from_tf = true;
  return T;
}

std::string unlinkedFrameHint(const BagInventory& inventory, const std::string& body_frame,
                              const std::string& frame) {
  const std::string body = stripSlash(body_frame);
  const std::string other = stripSlash(frame);
  auto known = [&](const std::string& f) {
    return hasFrame(inventory.tf_static, f) || hasFrame(inventory.tf_fallback, f);
  };
  const std::string where = inventory.tf_fallback.empty() ? "/tf_static" : "/tf_static or /tf";
  if (!known(body)) {
    std::set<std::string> frames;
    for (const StaticTransform& st : inventory.tf_static) frames.insert({st.parent, st.child});
    return fmt::format(
        "; the body frame '{}' appears nowhere in {} (frames in /tf_static: {}); set body_frame: in the "
        "config to the robot's body frame",
        body, where, frames.empty() ? "none" : fmt::format("{}", fmt::join(frames, ", ")));
  }
  if (other.empty()) return "; the messages have an empty frame_id";
  if (!known(other)) return fmt::format("; frame '{}' appears nowhere in {}", other, where);
  return fmt::format("; '{}' and '{}' are in {} trees that no transform connects", body, other, where);
}

std::vector<std::string> groundTruthCandidates(const BagInventory& inventory) {
  std::vector<std::string> out;
  for (const BagTopicInfo* t : topicsOfType(inventory, {kPoseStampedType, kOdometryType}))
    out.push_back(t->topic);
  return out;
}

BagInputConfig resolveInput(const BagInventory& inventory, BagInputConfig config,
                            std::vector<std::string>* notes) {
  auto note = [&](const std::string& text) {
    if (notes) notes->push_back(text);
  };
  const std::string& path = inventory.path;

  if (config.imu_topic.empty()) {
    const BagTopicInfo* imu = discoverSingle(inventory, {kImuType}, "IMU", "imu_topic", false);
    config.imu_topic = imu->topic;
    note("imu: " + describe(*imu));
  } else {
    requireTopic(inventory, config.imu_topic, {kImuType}, "imu");
  }

  detail::BagPtr bag;  // opened only when clouds must be looked at
  auto openBag = [&]() -> rosbag::Bag& {
    if (!bag) bag = detail::openBagForReading(path);
    return *bag;
  };
  auto first = [&](const std::string& topic) {
    try {
      return detail::firstCloud(openBag(), path, topic);
    } catch (const ros::Exception& e) {
      throw std::runtime_error(fmt::format("bag {}: topic {}: cannot read: {}", path, topic, e.what()));
    }
  };

  const bool discover_radars = config.radars.empty();
  if (discover_radars) {
    for (const BagTopicInfo* t : topicsOfType(inventory, {kCloudType})) {
      sensor_msgs::PointCloud2::ConstPtr cloud = first(t->topic);
      if (!cloud) {
        note(fmt::format("skipped cloud topic {}: no messages", t->topic));
        continue;
      }
      const detail::CloudBuffer buffer = detail::cloudBufferOf(*cloud);
      if (buffer.fields.empty()) {
        note(fmt::format("skipped cloud topic {}: all its {} clouds are empty, with no fields", t->topic,
                         t->message_count));
        continue;
      }
      if (!detail::findDopplerField(buffer.fields, "")) {
        note(fmt::format("skipped cloud topic {}: no Doppler field ({}) among its fields ({})", t->topic,
                         fmt::join(detail::defaultDopplerFields(), ", "),
                         detail::describeFields(buffer.fields)));
        continue;
      }
      RadarTopicConfig radar;
      radar.topic = t->topic;
      config.radars.push_back(radar);
    }
    if (config.radars.empty()) {
      throw std::runtime_error(
          fmt::format("bag {}: no {} topic with a Doppler field ({}); set the radar topics", path, kCloudType,
                      fmt::join(detail::defaultDopplerFields(), ", ")));
    }
  }

  for (std::size_t i = 0; i < config.radars.size(); ++i) {
    RadarTopicConfig& radar = config.radars[i];
    const std::string role = fmt::format("radar{}", i);
    const BagTopicInfo& info = requireTopic(inventory, radar.topic, {kCloudType}, role);
    sensor_msgs::PointCloud2::ConstPtr cloud = first(radar.topic);
    if (cloud) {
      const detail::CloudBuffer buffer = detail::cloudBufferOf(*cloud);
      const detail::CloudField* doppler = detail::findDopplerField(buffer.fields, radar.doppler_field);
      if (!doppler) {
        const std::string wanted = radar.doppler_field.empty()
                                       ? fmt::format("({})", fmt::join(detail::defaultDopplerFields(), ", "))
                                       : fmt::format("'{}'", radar.doppler_field);
        throw std::runtime_error(fmt::format("bag {}: topic {}: no Doppler field {}; fields present: {}",
                                             path, radar.topic, wanted,
                                             detail::describeFields(buffer.fields)));
      }
      if (discover_radars) {
        note(fmt::format("{}: {}, Doppler field '{}'", role, describe(info), doppler->name));
      }
      radar.doppler_field = doppler->name;
    }
    if (radar.trigger_topic.empty() && cloud && cloud->header.stamp.isZero()) {
      const std::vector<const BagTopicInfo*> headers = topicsOfType(inventory, {kHeaderType});
      if (headers.size() != 1) {
        throw std::runtime_error(
            fmt::format("bag {}: topic {}: scans have header.stamp 0 and no trigger_topic is set; cannot "
                        "choose one of {} {} "
                        "topics ({})",
                        path, radar.topic, headers.size(), kHeaderType, joinTopics(headers)));
      }
      radar.trigger_topic = headers.front()->topic;
      note(fmt::format(
          "{} trigger: {} ({}, {} msgs): scans on {} have header.stamp 0, their time is the trigger "
          "stamp with the same seq",
          role, radar.trigger_topic, kHeaderType, headers.front()->message_count, radar.topic));
    } else if (!radar.trigger_topic.empty()) {
      requireTopic(inventory, radar.trigger_topic, {kHeaderType}, role + " trigger");
    }
  }

  if (!config.pressure_topic.empty()) {
    requireTopic(inventory, config.pressure_topic, {kFluidPressureType}, "pressure");
  } else {
    // Not fused unless asked for (a barometer in a ventilated mine can do harm), but said.
    for (const BagTopicInfo* t : topicsOfType(inventory, {kFluidPressureType}))
      note(fmt::format("barometer: {} ({} messages) not used; set input.pressure_topic: {} to fuse it",
                       t->topic, t->message_count, t->topic));
  }

  if (!inventory.tf_fallback.empty()) {
    std::vector<std::string> pairs;
    for (const StaticTransform& st : inventory.tf_fallback) pairs.push_back(st.parent + " -> " + st.child);
    note(fmt::format(
        "tf: {} transform(s) not on /tf_static taken from /tf for frames /tf_static does not link, the first "
        "of each pair (within {} s of the first /tf message), assumed static: {}",
        pairs.size(), kTfFallbackSeconds, fmt::join(pairs, ", ")));
  }

  if (config.ground_truth_topic == "auto") {
    const BagTopicInfo* gt = discoverSingle(inventory, {kPoseStampedType, kOdometryType}, "ground-truth",
                                            "ground_truth_topic", true);
    config.ground_truth_topic = gt ? gt->topic : "";
    note(gt ? "ground truth: " + describe(*gt)
            : fmt::format("ground truth: none (no {} or {} topic)", kPoseStampedType, kOdometryType));
  } else if (!config.ground_truth_topic.empty()) {
    requireTopic(inventory, config.ground_truth_topic, {kPoseStampedType, kOdometryType}, "ground-truth");
  }
  return config;
}

}  // namespace mrio
