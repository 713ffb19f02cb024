#include "mrio/pipeline/run_config.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <set>
#include <stdexcept>

#include "mrio/config/yaml_reader.h"
#include "mrio/core/options_visitor.h"

namespace mrio {

namespace {

void visitFilter(OptionsVisitor& v, RadarFilter& f) {
  v.field("inner_radius", f.inner_radius);
  v.field("outer_radius", f.outer_radius);
  v.field("z_min", f.z_min);
  v.field("z_max", f.z_max);
  v.field("min_intensity", f.min_intensity);
  v.field("max_abs_doppler", f.max_abs_doppler);
}

std::string validateFilter(const RadarFilter& f) {
  if (!(f.inner_radius >= 0.0)) return "inner_radius must be >= 0";
  if (!(f.outer_radius > f.inner_radius)) return "outer_radius must be > inner_radius";
  if (!(f.z_max > f.z_min)) return "z_max must be > z_min";
  if (!(f.max_abs_doppler > 0.0)) return "max_abs_doppler must be > 0";
  return "";
}

Pose3 readPose(YamlSection& s) {
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector4d q(0.0, 0.0, 0.0, 1.0);
  s.require("translation", t);
  s.require("rotation_xyzw", q);
  if (std::abs(q.norm() - 1.0) > 1e-3)
    s.fail("rotation_xyzw", fmt::format("must be a unit quaternion (norm {:.6f})", q.norm()));
  s.finish();
  Pose3 T;
  T.p = t;
  T.q = Eigen::Quaterniond(q(3), q(0), q(1), q(2)).normalized();
  return T;
}

RadarFilter readFilter(YamlSection& s, RadarFilter f, const std::string& key_for_errors) {
  YamlReadVisitor v(s);
  visitFilter(v, f);
  const std::string err = validateFilter(f);
  if (!err.empty()) s.fail(key_for_errors, err);
  return f;
}

constexpr const char* kPoseStampedType = "geometry_msgs/PoseStamped";
constexpr const char* kOdometryType = "nav_msgs/Odometry";
constexpr const char* kCloudType = "sensor_msgs/PointCloud2";

std::string stripSlash(const std::string& frame) {
  return !frame.empty() && frame.front() == '/' ? frame.substr(1) : frame;
}

/// /tf_static frames whose name contains "imu" (any case) that are neither the body frame nor the
/// frame of any topic or configured radar: where an IMU without a frame_id probably sits.
std::vector<std::string> unusedImuFrames(const BagInventory& inventory, const RunConfig& config) {
  std::set<std::string> used{stripSlash(config.body_frame)};
  for (const BagTopicInfo& t : inventory.topics) used.insert(stripSlash(t.frame_id));
  for (const RadarSetup& r : config.radars) used.insert(stripSlash(r.frame_id));
  std::set<std::string> out;
  for (const StaticTransform& st : inventory.tf_static)
    for (const std::string& f : {st.parent, st.child}) {
      std::string lower = f;
      std::transform(lower.begin(), lower.end(), lower.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (lower.find("imu") != std::string::npos && !used.count(stripSlash(f))) out.insert(stripSlash(f));
    }
  return {out.begin(), out.end()};
}

const RadarSetup* findSetup(const RunConfig& config, const std::string& topic) {
  for (const RadarSetup& r : config.radars)
    if (r.input.topic == topic) return &r;
  return nullptr;
}

/// A radar topic's frame: the config's, else its messages' frame_id ("" when neither says).
std::string radarFrame(const RadarSetup* setup, const BagInventory& inventory, const std::string& topic) {
  if (setup && !setup->frame_id.empty()) return setup->frame_id;
  const BagTopicInfo* info = inventory.find(topic);
  return info ? info->frame_id : "";
}

/// Where `default_body` appears nowhere in /tf_static (or the /tf fallback): the one frame that is
/// a parent but never a child there and links to every sensor frame (a tree rooted at
/// base_footprint or body instead of base_link). nullopt when the default is there, there are no
/// sensor frames, or the root is not unique.
std::optional<std::string> sensorTreeRoot(const BagInventory& inventory, const std::string& default_body,
                                          const std::vector<std::string>& sensor_frames) {
  const std::string body = stripSlash(default_body);
  std::set<std::string> parents, children;
  for (const std::vector<StaticTransform>* set : {&inventory.tf_static, &inventory.tf_fallback})
    for (const StaticTransform& st : *set) {
      parents.insert(stripSlash(st.parent));
      children.insert(stripSlash(st.child));
    }
  if (sensor_frames.empty() || parents.count(body) || children.count(body)) return std::nullopt;
  std::vector<std::string> roots;
  for (const std::string& p : parents) {
    if (children.count(p)) continue;
    bool links_all = true;
    for (const std::string& f : sensor_frames) {
      bool from_tf = false;
      if (stripSlash(f) != p && !lookupStatic(inventory, p, f, &from_tf)) links_all = false;
    }
    if (links_all) roots.push_back(p);
  }
  if (roots.size() != 1) return std::nullopt;
  return roots.front();
}

/// When radar discovery found nothing, the cloud topics resolveInput skipped (with their fields,
/// from its notes) and the config key that names another Doppler field; "" otherwise.
std::string radarDiscoveryHint(const BagInventory& inventory, const BagInputConfig& input,
                               const std::vector<std::string>& notes) {
  if (!input.radars.empty()) return "";
  const std::string skipped = "skipped cloud topic ";
  // "TOPIC: why" notes, topics with the same reason (a rig's radars alike) listed together.
  std::vector<std::pair<std::string, std::vector<std::string>>> by_reason;
  bool any_radar = false;
  for (const std::string& n : notes) {
    if (n.rfind("radar", 0) == 0) any_radar = true;
    if (n.rfind(skipped, 0) != 0) continue;
    const std::string rest = n.substr(skipped.size());
    const std::size_t colon = rest.find(": ");
    const std::string topic = rest.substr(0, colon);
    const std::string reason = colon == std::string::npos ? "" : rest.substr(colon + 2);
    auto it =
        std::find_if(by_reason.begin(), by_reason.end(), [&](const auto& g) { return g.first == reason; });
    if (it == by_reason.end()) it = by_reason.insert(by_reason.end(), {reason, {}});
    it->second.push_back(topic);
  }
  if (any_radar) return "";
  if (by_reason.empty()) {
    const bool any_cloud = std::any_of(inventory.topics.begin(), inventory.topics.end(),
                                       [](const BagTopicInfo& t) { return t.datatype == kCloudType; });
    return any_cloud ? "" : fmt::format(" (the bag has no {} topic at all)", kCloudType);
  }
  std::string seen;
  for (const auto& [reason, topics] : by_reason)
    seen += fmt::format("{}{}{}{}", seen.empty() ? "" : "; ", fmt::join(topics, ", "),
                        reason.empty() ? "" : ": ", reason);
  return fmt::format(
      ". {} topics found: {}. If the Doppler is under another name (e.g. radial_velocity), list the radars "
      "in the config with it: radars: [{{topic: TOPIC, doppler_field: NAME}}, ...]",
      kCloudType, seen);
}

RunConfig parse(YamlSection root) {
  RunConfig c;
  c.source = root.file();
  if (root.has("input")) {
    YamlSection in = root.section("input");
    in.read("imu_topic", c.input.imu_topic);
    in.read("ground_truth_topic", c.input.ground_truth_topic);
    in.read("pressure_topic", c.input.pressure_topic);
    in.read("reorder_window_s", c.input.reorder_window_s);
    if (!(c.input.reorder_window_s >= 0.0)) in.fail("reorder_window_s", "must be >= 0");
    in.finish();
  }
  c.body_frame_given = root.has("body_frame");
  root.read("body_frame", c.body_frame);
  if (root.has("imu")) {
    YamlSection imu = root.section("imu");
    imu.read("frame_id", c.imu_frame);
    if (imu.has("T_bi")) {
      YamlSection pose = imu.section("T_bi");
      c.T_bi = readPose(pose);
    }
    imu.finish();
  }
  if (root.has("radar_defaults")) {
    YamlSection d = root.section("radar_defaults");
    c.radar_filter = readFilter(d, c.radar_filter, "inner_radius");
    d.finish();
  }
  std::set<std::string> topics;
  for (YamlSection& r : root.sequence("radars")) {
    RadarSetup setup;
    r.require("topic", setup.input.topic);
    if (!topics.insert(setup.input.topic).second) r.fail("topic", "names a topic used by another radar");
    r.read("name", setup.name);
    r.read("trigger_topic", setup.input.trigger_topic);
    r.read("doppler_field", setup.input.doppler_field);
    r.read("intensity_field", setup.input.intensity_field);
    r.read("frame_id", setup.frame_id);
    r.read("time_offset_s", setup.time_offset_s);
    setup.input.time_offset = fromSeconds(setup.time_offset_s);
    if (r.has("T_br")) {
      YamlSection pose = r.section("T_br");
      setup.T_br = readPose(pose);
    }
    if (r.has("filter")) {
      YamlSection f = r.section("filter");
      setup.filter = readFilter(f, c.radar_filter, "inner_radius");
      f.finish();
    }
    r.finish();
    c.radars.push_back(setup);
  }
  std::string estimator = c.estimator;
  root.read("estimator", estimator);
  const std::vector<std::string> known = availableEstimators();
  if (std::find(known.begin(), known.end(), estimator) == known.end())
    root.fail("estimator",
              fmt::format("names no estimator: '{}' (available: {})", estimator, fmt::join(known, ", ")));
  c.estimator = estimator;
  {
    YamlReadVisitor v(root);
    v.section("estimators", [&](OptionsVisitor& s) { visitOptions(s, c.estimators); });
    v.section("map", [&](OptionsVisitor& s) { visitOptions(s, c.map); });
  }
  root.finish();
  if (root.has("estimators")) {
    // The same ekf_rio keys once more, on x-RIO's defaults (the strict checks ran above).
    YamlSection estimators = root.section("estimators");
    if (estimators.has("ekf_rio")) {
      YamlSection ekf_rio = estimators.section("ekf_rio");
      YamlReadVisitor v(ekf_rio);
      visitOptions(v, c.ekf_rio_on_x_rio_defaults);
    }
  }
  // (Not when EKF-RIO's are named: keys that only x-RIO's values would make invalid do not matter.)
  const std::string e0 =
      c.estimators.ekf_rio.published_defaults == "ekf_rio" ? "" : c.ekf_rio_on_x_rio_defaults.validate();
  if (!e0.empty()) throw ConfigError(c.source + ": estimators.ekf_rio (on x-RIO's defaults): " + e0);
  const std::string e1 = validate(c.estimators);
  if (!e1.empty()) throw ConfigError(c.source + ": estimators." + e1);
  const std::string e2 = c.map.validate();
  if (!e2.empty()) throw ConfigError(c.source + ": " + e2);
  return c;
}

}  // namespace

RunConfig loadRunConfig(const std::string& path) { return parse(YamlSection::loadFile(path)); }
RunConfig loadRunConfigFromString(const std::string& yaml, const std::string& name) {
  return parse(YamlSection::loadString(yaml, name));
}

ResolvedRun resolveRun(const RunConfig& requested, const BagInventory& inventory,
                       const std::string& ground_truth_option) {
  RunConfig config = requested;  // body_frame may be inferred below
  ResolvedRun out;
  BagInputConfig input = config.input;
  input.radars.clear();
  for (const RadarSetup& r : config.radars) input.radars.push_back(r.input);
  // Checked before resolveInput so the message names the option the user actually has.
  if (input.ground_truth_topic == "auto") {
    const std::vector<std::string> candidates = groundTruthCandidates(inventory);
    if (candidates.size() > 1)
      throw std::runtime_error(
          fmt::format("bag {}: cannot choose the ground-truth topic: {} {} or {} topics ({}); {}",
                      inventory.path, candidates.size(), kPoseStampedType, kOdometryType,
                      fmt::join(candidates, ", "), ground_truth_option));
  }
  try {
    out.input = resolveInput(inventory, input, &out.notes);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(e.what() + radarDiscoveryHint(inventory, input, out.notes));
  }

  // IMU extrinsic.
  const BagTopicInfo* imu_info = inventory.find(out.input.imu_topic);
  const std::string imu_frame =
      !config.imu_frame.empty() ? config.imu_frame : (imu_info ? imu_info->frame_id : "");
  if (!config.body_frame_given) {
    std::vector<std::string> sensor_frames;
    if (!imu_frame.empty()) sensor_frames.push_back(imu_frame);
    for (const RadarTopicConfig& topic : out.input.radars) {
      const std::string frame = radarFrame(findSetup(config, topic.topic), inventory, topic.topic);
      if (!frame.empty()) sensor_frames.push_back(frame);
    }
    if (std::optional<std::string> root = sensorTreeRoot(inventory, config.body_frame, sensor_frames)) {
      out.notes.push_back(fmt::format(
          "body frame: '{}', the root of the /tf_static tree the IMU and radar frames hang from ('{}' is not "
          "in it; set body_frame: in the config to choose another)",
          *root, config.body_frame));
      config.body_frame = *root;
    }
  }
  out.body_frame = config.body_frame;
  if (config.T_bi) {
    out.rig.T_bi = *config.T_bi;
    out.notes.push_back("imu extrinsic T_bi: from the config");
  } else if (imu_frame.empty()) {
    // An empty frame_id says nothing: identity only when /tf_static has no frame for the IMU either.
    const std::vector<std::string> imu_like = unusedImuFrames(inventory, config);
    if (!imu_like.empty())
      throw std::runtime_error(fmt::format(
          "{}: the Imu messages on {} have an empty frame_id, but /tf_static has {} no topic uses ({}): "
          "{}; set imu.frame_id (e.g. imu.frame_id: {}) or imu.T_bi in the config",
          inventory.path, out.input.imu_topic, imu_like.size() == 1 ? "an IMU-like frame" : "IMU-like frames",
          fmt::join(imu_like, ", "),
          imu_like.size() == 1 ? "it is probably the IMU's, so identity would be a guess"
                               : "one of them is probably the IMU's",
          imu_like.front()));
    out.notes.push_back(fmt::format(
        "imu extrinsic T_bi: identity assumed (the Imu messages on {} have an empty frame_id and /tf_static "
        "has no unused IMU frame; set imu.frame_id or imu.T_bi if the IMU is not at the body frame '{}')",
        out.input.imu_topic, config.body_frame));
  } else if (imu_frame == config.body_frame) {
    out.notes.push_back("imu extrinsic T_bi: identity (IMU frame '" + imu_frame + "' is the body frame)");
  } else if (bool from_tf = false; auto T = lookupStatic(inventory, config.body_frame, imu_frame, &from_tf)) {
    out.rig.T_bi = *T;
    out.notes.push_back(std::string("imu extrinsic T_bi: ") +
                        (from_tf ? "/tf (assumed static) " : "/tf_static ") + config.body_frame + " -> " +
                        imu_frame);
  } else {
    throw std::runtime_error(
        fmt::format("{}: no extrinsic for the IMU: frame '{}' is not linked to body frame '{}' in "
                    "/tf_static{}; set imu.T_bi in the config",
                    inventory.path, imu_frame, config.body_frame,
                    unlinkedFrameHint(inventory, config.body_frame, imu_frame)));
  }

  // Radar extrinsics, in the order of the resolved topics (radar_id = index).
  for (std::size_t i = 0; i < out.input.radars.size(); ++i) {
    const RadarTopicConfig& topic = out.input.radars[i];
    const RadarSetup* setup = findSetup(config, topic.topic);
    RadarExtrinsic radar;
    radar.topic = topic.topic;
    radar.name = setup && !setup->name.empty() ? setup->name : topic.topic;
    radar.frame_id = radarFrame(setup, inventory, topic.topic);
    radar.filter = setup && setup->filter ? *setup->filter : config.radar_filter;
    radar.time_offset = fromSeconds(setup ? setup->time_offset_s : 0.0);
    bool from_tf = false;
    if (setup && setup->T_br) {
      radar.T_br = *setup->T_br;
      out.notes.push_back("radar " + radar.name + " extrinsic: from the config");
    } else if (auto T = lookupStatic(inventory, config.body_frame, radar.frame_id, &from_tf);
               T && !radar.frame_id.empty()) {
      radar.T_br = *T;
      out.notes.push_back("radar " + radar.name +
                          " extrinsic: " + (from_tf ? "/tf (assumed static) " : "/tf_static ") +
                          config.body_frame + " -> " + radar.frame_id);
    } else {
      throw std::runtime_error(fmt::format(
          "{}: no extrinsic for radar topic {}: frame '{}' is not linked to body frame '{}' in /tf_static{}; "
          "set T_br for this topic under radars: in the config",
          inventory.path, topic.topic, radar.frame_id, config.body_frame,
          radar.frame_id.empty() ? "" : unlinkedFrameHint(inventory, config.body_frame, radar.frame_id)));
    }
    out.rig.radars.push_back(radar);
  }
  return out;
}

namespace {
std::string poseJson(const Pose3& T) {
  return fmt::format("{{\"translation\": [{}, {}, {}], \"rotation_xyzw\": [{}, {}, {}, {}]}}",
                     jsonNumber(T.p.x()), jsonNumber(T.p.y()), jsonNumber(T.p.z()), jsonNumber(T.q.x()),
                     jsonNumber(T.q.y()), jsonNumber(T.q.z()), jsonNumber(T.q.w()));
}
}  // namespace

EstimatorSettings RunConfig::autoPublishedDefaults() {
  EstimatorSettings s;
  s.ekf_rio.published_defaults = "auto";
  return s;
}

EstimatorSettings estimatorSettingsFor(const RunConfig& config, const Rig& rig) {
  EstimatorSettings s = config.estimators;
  const std::string defaults = resolvePublishedDefaults(s.ekf_rio.published_defaults, rig.radars.size());
  if (defaults == "x_rio") s.ekf_rio = config.ekf_rio_on_x_rio_defaults;
  s.ekf_rio.published_defaults = defaults;
  return s;
}

std::string effectiveConfigJson(const RunConfig& config, const ResolvedRun& resolved) {
  RunConfig c = config;  // the visitor API is symmetric (read/write) and takes non-const refs
  std::string radars;
  for (std::size_t i = 0; i < resolved.rig.radars.size(); ++i) {
    RadarExtrinsic r = resolved.rig.radars[i];
    const RadarTopicConfig& in = resolved.input.radars[i];
    JsonEchoVisitor f;
    visitFilter(f, r.filter);
    radars += fmt::format(
        "{}{{\"name\": {}, \"topic\": {}, \"trigger_topic\": {}, \"doppler_field\": {}, \"frame_id\": {}, "
        "\"time_offset_s\": {}, \"T_br\": {}, \"filter\": {}}}",
        i ? ", " : "", jsonEscape(r.name), jsonEscape(in.topic), jsonEscape(in.trigger_topic),
        jsonEscape(in.doppler_field.empty() ? "(auto)" : in.doppler_field), jsonEscape(r.frame_id),
        jsonNumber(toSeconds(r.time_offset)), poseJson(r.T_br), f.str());
  }
  c.estimators = estimatorSettingsFor(config, resolved.rig);  // what runs
  JsonEchoVisitor est;
  visitOptions(est, c.estimators);
  JsonEchoVisitor map;
  visitOptions(map, c.map);
  return fmt::format(
      "{{\"source\": {}, \"input\": {{\"imu_topic\": {}, \"ground_truth_topic\": {}, \"pressure_topic\": {}, "
      "\"reorder_window_s\": {}}}, "
      "\"body_frame\": {}, \"imu\": {{\"T_bi\": {}}}, \"radars\": [{}], \"estimator\": {}, \"estimators\": "
      "{}, "
      "\"map\": {}}}",
      jsonEscape(config.source), jsonEscape(resolved.input.imu_topic),
      jsonEscape(resolved.input.ground_truth_topic), jsonEscape(resolved.input.pressure_topic),
      jsonNumber(config.input.reorder_window_s),
      jsonEscape(resolved.body_frame.empty() ? config.body_frame : resolved.body_frame),
      poseJson(resolved.rig.T_bi), radars, jsonEscape(config.estimator), est.str(), map.str());
}

}  // namespace mrio
