#include "mrio/pipeline/run_config.h"

#include <fmt/format.h>

#include <algorithm>
#include <set>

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

ResolvedRun resolveRun(const RunConfig& config, const BagInventory& inventory) {
  ResolvedRun out;
  BagInputConfig input = config.input;
  input.radars.clear();
  for (const RadarSetup& r : config.radars) input.radars.push_back(r.input);
  out.input = resolveInput(inventory, input, &out.notes);

  // IMU extrinsic.
  const BagTopicInfo* imu_info = inventory.find(out.input.imu_topic);
  const std::string imu_frame =
      !config.imu_frame.empty() ? config.imu_frame : (imu_info ? imu_info->frame_id : "");
  if (config.T_bi) {
    out.rig.T_bi = *config.T_bi;
    out.notes.push_back("imu extrinsic T_bi: from the config");
  } else if (imu_frame.empty() || imu_frame == config.body_frame) {
    out.notes.push_back("imu extrinsic T_bi: identity (IMU frame '" + imu_frame + "' is the body frame)");
  } else if (auto T = lookupStatic(inventory, config.body_frame, imu_frame)) {
    out.rig.T_bi = *T;
    out.notes.push_back("imu extrinsic T_bi: /tf_static " + config.body_frame + " -> " + imu_frame);
  } else {
    throw std::runtime_error(
        fmt::format("{}: no extrinsic for the IMU: frame '{}' is not linked to body frame '{}' in "
                    "/tf_static; set imu.T_bi "
                    "in the config",
                    inventory.path, imu_frame, config.body_frame));
  }

  // Radar extrinsics, in the order of the resolved topics (radar_id = index).
  for (std::size_t i = 0; i < out.input.radars.size(); ++i) {
    const RadarTopicConfig& topic = out.input.radars[i];
    const RadarSetup* setup = nullptr;
    for (const RadarSetup& r : config.radars)
      if (r.input.topic == topic.topic) setup = &r;
    RadarExtrinsic radar;
    radar.topic = topic.topic;
    radar.name = setup && !setup->name.empty() ? setup->name : topic.topic;
    const BagTopicInfo* info = inventory.find(topic.topic);
    radar.frame_id = setup && !setup->frame_id.empty() ? setup->frame_id : (info ? info->frame_id : "");
    radar.filter = setup && setup->filter ? *setup->filter : config.radar_filter;
    radar.time_offset = fromSeconds(setup ? setup->time_offset_s : 0.0);
    if (setup && setup->T_br) {
      radar.T_br = *setup->T_br;
      out.notes.push_back("radar " + radar.name + " extrinsic: from the config");
    } else if (auto T = lookupStatic(inventory, config.body_frame, radar.frame_id);
               T && !radar.frame_id.empty()) {
      radar.T_br = *T;
      out.notes.push_back("radar " + radar.name + " extrinsic: /tf_static " + config.body_frame + " -> " +
                          radar.frame_id);
    } else {
      throw std::runtime_error(
          fmt::format("{}: no extrinsic for radar topic {}: frame '{}' is not linked to body frame '{}' in "
                      "/tf_static; set "
                      "T_br for this topic under radars: in the config",
                      inventory.path, topic.topic, radar.frame_id, config.body_frame));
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
      jsonNumber(config.input.reorder_window_s), jsonEscape(config.body_frame), poseJson(resolved.rig.T_bi),
      radars, jsonEscape(config.estimator), est.str(), map.str());
}

}  // namespace mrio
