#include "mrio/sim/sim_io.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "mrio/core/options_visitor.h"
#include "mrio/drivers/bag_writer.h"
#include "mrio/pipeline/run_config.h"

namespace mrio::sim {

namespace fs = std::filesystem;

SimRig loadSimRig(const std::string& path) {
  const RunConfig c = loadRunConfig(path);
  SimRig rig;
  rig.body_frame = c.body_frame;
  rig.imu_frame = c.imu_frame.empty() ? "imu_link" : c.imu_frame;
  rig.T_bi = c.T_bi ? *c.T_bi : Pose3{};
  for (const RadarSetup& r : c.radars) {
    SimRadar radar;
    radar.topic = r.input.topic;
    radar.name = !r.name.empty() ? r.name : r.input.topic;
    radar.frame_id = !r.frame_id.empty() ? r.frame_id : "radar_" + radar.name;
    if (!r.T_br) throw std::runtime_error(path + ": radar " + radar.name + ": the simulator needs T_br");
    radar.T_br = *r.T_br;
    rig.radars.push_back(radar);
  }
  if (rig.radars.empty()) throw std::runtime_error(path + ": no radars in the rig");
  return rig;
}

SimRig selectRadars(const SimRig& rig, const std::string& spec) {
  if (spec.empty() || spec == "all") return rig;
  SimRig out = rig;
  out.radars.clear();
  const bool all_digits =
      std::all_of(spec.begin(), spec.end(), [](unsigned char c) { return std::isdigit(c); });
  const int n_rig = static_cast<int>(rig.radars.size());
  if (all_digits) {
    const int n = std::atoi(spec.c_str());
    if (n < 1 || n > n_rig) {
      throw std::invalid_argument(fmt::format("--radars {}: the rig has {} radars", spec, n_rig));
    }
    out.radars.assign(rig.radars.begin(), rig.radars.begin() + n);
    return out;
  }
  std::size_t pos = 0;
  while (pos <= spec.size()) {
    const std::size_t comma = std::min(spec.find(',', pos), spec.size());
    std::string item = spec.substr(pos, comma - pos);
    pos = comma + 1;
    if (item.empty()) continue;
    int index = -1;
    for (int i = 0; i < n_rig; ++i) {
      if (rig.radars[static_cast<std::size_t>(i)].name == item) index = i;
    }
    if (index < 0) {
      std::string digits = item;
      if (!digits.empty() && (digits[0] == 'R' || digits[0] == 'r')) digits = digits.substr(1);
      if (!digits.empty() &&
          std::all_of(digits.begin(), digits.end(), [](unsigned char c) { return std::isdigit(c); })) {
        index = std::atoi(digits.c_str()) - 1;
      }
    }
    if (index < 0 || index >= n_rig) {
      std::string names;
      for (const SimRadar& r : rig.radars) names += (names.empty() ? "" : ", ") + r.name;
      throw std::invalid_argument(
          fmt::format("--radars: no radar '{}' in the rig (names: {}; or 1-based indices)", item, names));
    }
    for (const SimRadar& r : out.radars) {
      if (r.name == rig.radars[static_cast<std::size_t>(index)].name) {
        throw std::invalid_argument(fmt::format("--radars: radar '{}' listed twice", item));
      }
    }
    out.radars.push_back(rig.radars[static_cast<std::size_t>(index)]);
  }
  if (out.radars.empty()) throw std::invalid_argument("--radars: no radar selected");
  return out;
}

std::string findConfigFile(const std::string& name) {
  std::vector<fs::path> tried;
  auto found = [&](const fs::path& p) {
    tried.push_back(p);
    std::error_code ec;
    return fs::is_regular_file(p, ec);
  };
  if (found(name)) return name;
  if (!fs::path(name).is_absolute()) {
    if (const char* env = std::getenv("MRIO_CONFIG_DIR"); env && *env) {
      if (found(fs::path(env) / name)) return (fs::path(env) / name).string();
    }
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) {
      const fs::path installed = exe.parent_path() / ".." / "share" / "mrio" / "config" / name;
      if (found(installed)) return installed.lexically_normal().string();
    }
    // Build-tree use: this file lives in tools/sim/src/ of the source tree.
    const fs::path source = fs::path(__FILE__).parent_path() / ".." / ".." / ".." / "config" / name;
    if (found(source)) return source.lexically_normal().string();
  }
  std::string where;
  for (const fs::path& p : tried) where += (where.empty() ? "" : ", ") + p.lexically_normal().string();
  throw std::runtime_error(fmt::format("cannot find config file '{}' (tried {})", name, where));
}

ImuProfile loadNamedImuProfile(const std::string& name_or_path, std::string* resolved_path) {
  const bool is_path = name_or_path.find('/') != std::string::npos ||
                       (name_or_path.size() > 5 && name_or_path.substr(name_or_path.size() - 5) == ".yaml");
  const std::string path = findConfigFile(is_path ? name_or_path : "imu_" + name_or_path + ".yaml");
  if (resolved_path) *resolved_path = path;
  return loadImuProfile(path);
}

SimOutputPaths outputPaths(const std::string& bag_path) {
  std::string stem = bag_path;
  if (stem.size() > 4 && stem.substr(stem.size() - 4) == ".bag") stem = stem.substr(0, stem.size() - 4);
  return {bag_path, stem + ".gt.tum", stem + ".json"};
}

void writeBag(const SimResult& r, const std::string& path) {
  const SimOptions& o = r.options;
  BagWriter bag(path);
  std::vector<std::pair<std::string, std::string>> edges = {{o.rig.body_frame, o.rig.imu_frame}};
  std::vector<Pose3> transforms = {o.rig.T_bi};
  for (const SimRadar& radar : o.rig.radars) {
    edges.emplace_back(o.rig.body_frame, radar.frame_id);
    transforms.push_back(radar.T_br);
  }
  bag.writeTfStatic(r.t0, edges, transforms);
  // Merge the streams (IMU, clouds, ground truth, barometer) in stamp order, as a recorder would see them.
  std::size_t i_imu = 0, i_scan = 0, i_gt = 0, i_baro = 0;
  std::vector<std::uint32_t> cloud_seq(o.rig.radars.size(), 0);
  std::uint32_t imu_seq = 0;
  const Timestamp kEnd = std::numeric_limits<Timestamp>::max();
  while (true) {
    const Timestamp t_imu = i_imu < r.imu.size() ? r.imu[i_imu].t : kEnd;
    const Timestamp t_scan = i_scan < r.scans.size() ? r.scans[i_scan].t : kEnd;
    const Timestamp t_gt = i_gt < r.ground_truth.size() ? r.ground_truth[i_gt].t : kEnd;
    const Timestamp t_baro = i_baro < r.pressure.size() ? r.pressure[i_baro].t : kEnd;
    if (t_imu == kEnd && t_scan == kEnd && t_gt == kEnd && t_baro == kEnd) break;
    if (t_baro < t_imu && t_baro <= t_scan && t_baro <= t_gt) {
      bag.writePressure(o.baro.topic, o.rig.imu_frame, r.pressure[i_baro++]);
    } else if (t_imu <= t_scan && t_imu <= t_gt) {
      bag.writeImu(o.imu_topic, o.rig.imu_frame, r.imu[i_imu++], imu_seq++);
    } else if (t_scan <= t_gt) {
      const SimScan& s = r.scans[i_scan++];
      const SimRadar& radar = o.rig.radars[static_cast<std::size_t>(s.radar)];
      bag.writeCloud(radar.topic, radar.frame_id, s.t, s.points, CloudLayout{},
                     cloud_seq[static_cast<std::size_t>(s.radar)]++);
    } else {
      const StampedPose& p = r.ground_truth[i_gt++];
      bag.writePose(o.ground_truth_topic, o.world_frame, p.t, p.T_wb);
    }
  }
  bag.close();
}

void writeGroundTruthTum(const SimResult& r, const std::string& path) { writeTum(path, r.ground_truth); }

namespace {

std::string poseJson(const Pose3& T) {
  return fmt::format("{{\"translation\": [{}, {}, {}], \"rotation_xyzw\": [{}, {}, {}, {}]}}",
                     jsonNumber(T.p.x()), jsonNumber(T.p.y()), jsonNumber(T.p.z()), jsonNumber(T.q.x()),
                     jsonNumber(T.q.y()), jsonNumber(T.q.z()), jsonNumber(T.q.w()));
}
std::string vec(const Eigen::Vector3d& v) {
  return fmt::format("[{}, {}, {}]", jsonNumber(v.x()), jsonNumber(v.y()), jsonNumber(v.z()));
}
std::string intervals(const std::vector<Interval>& list) {
  std::string out;
  for (const Interval& i : list)
    out += fmt::format("{}[{}, {}]", out.empty() ? "" : ", ", jsonNumber(i.begin), jsonNumber(i.end));
  return "[" + out + "]";
}
std::string statsJson(const PointStats& s) {
  return fmt::format(
      "{{\"frames\": {}, \"points\": {}, \"empty_frames\": {}, \"mean\": {}, \"p10\": {}, \"p50\": {}, "
      "\"p90\": {}, "
      "\"max\": {}, \"static\": {}, \"person\": {}, \"multipath\": {}, \"mirror\": {}}}",
      s.frames, s.points, s.empty_frames, jsonNumber(s.mean), jsonNumber(s.p10), jsonNumber(s.p50),
      jsonNumber(s.p90), jsonNumber(s.max), s.by_kind[0], s.by_kind[1], s.by_kind[2], s.by_kind[3]);
}

}  // namespace

void writeSidecar(const SimResult& r, const SimOutputPaths& paths) {
  SimOptions o = r.options;  // the visitors take non-const references
  const Scenario& sc = r.scenario;
  std::string radars;
  for (std::size_t i = 0; i < o.rig.radars.size(); ++i) {
    const SimRadar& radar = o.rig.radars[i];
    radars += fmt::format(
        "{}{{\"name\": {}, \"topic\": {}, \"frame_id\": {}, \"T_br\": {}, \"first_frame_s\": {}, "
        "\"points\": {}}}",
        i ? ", " : "", jsonEscape(radar.name), jsonEscape(radar.topic), jsonEscape(radar.frame_id),
        poseJson(radar.T_br), jsonNumber(r.radar_phase[i]), statsJson(pointStats(r, static_cast<int>(i))));
  }
  std::string t, accel, gyro;
  for (const BiasSample& b : r.bias_history) {
    const char* sep = t.empty() ? "" : ", ";
    t += sep + jsonNumber(b.t);
    accel += sep + vec(b.accel);
    gyro += sep + vec(b.gyro);
  }
  JsonEchoVisitor imu_echo;
  visitOptions(imu_echo, o.imu);
  JsonEchoVisitor radar_echo;
  visitOptions(radar_echo, o.radar);
  const double moving_from = sc.motion_start;
  std::string json = fmt::format(
      "{{\n\"generator\": \"mrio sim\",\n"
      "\"scenario\": {{\"name\": {}, \"description\": {}, \"seed\": {}, \"duration_scale\": {}, "
      "\"path_length_m\": {}, "
      "\"duration_s\": {}, \"people\": {}, \"ghosts\": {}, \"noise_free\": {}}},\n"
      "\"files\": {{\"bag\": {}, \"ground_truth_tum\": {}}},\n"
      "\"start_stamp\": {}, \"t0_ns\": {},\n"
      "\"true_start_of_motion_s\": {}, \"true_start_of_motion_stamp\": {},\n"
      "\"standstills_s\": {}, \"pivots_s\": {},\n"
      "\"topics\": {{\"imu\": {}, \"ground_truth\": {}, \"ground_truth_frame\": {}, \"pressure\": {}}},\n"
      "\"rig\": {{\"body_frame\": {}, \"imu\": {{\"frame_id\": {}, \"T_bi\": {}}}, \"radars\": [{}]}},\n"
      "\"imu_profile\": {},\n\"radar_model\": {},\n"
      "\"ahrs_yaw_offset_rad\": {},\n"
      "\"bias_history\": {{\"frame\": \"imu\", \"rate_hz\": {}, \"t_s\": [{}],\n\"accel\": [{}],\n\"gyro\": "
      "[{}]}},\n"
      "\"stats\": {{\"imu_messages\": {}, \"radar_frames\": {}, \"ground_truth_poses\": {}, \"points\": {}, "
      "\"generation_s\": {}}}\n}}\n",
      jsonEscape(sc.name), jsonEscape(sc.description), o.seed, jsonNumber(o.duration_scale),
      jsonNumber(sc.path_length), jsonNumber(r.duration), sc.people.size(), o.ghosts ? "true" : "false",
      o.noise_free ? "true" : "false", jsonEscape(fs::path(paths.bag).filename().string()),
      jsonEscape(fs::path(paths.tum).filename().string()), jsonEscape(formatTime(r.t0)), r.t0,
      jsonNumber(moving_from), jsonEscape(formatTime(r.stamp(moving_from))), intervals(sc.standstills),
      intervals(sc.pivots), jsonEscape(o.imu_topic), jsonEscape(o.ground_truth_topic),
      jsonEscape(o.world_frame), jsonEscape(o.baro.enabled ? o.baro.topic : ""), jsonEscape(o.rig.body_frame),
      jsonEscape(o.rig.imu_frame), poseJson(o.rig.T_bi), radars, imu_echo.str(), radar_echo.str(),
      jsonNumber(r.ahrs_yaw_offset), jsonNumber(o.bias_history_rate_hz), t, accel, gyro, r.imu.size(),
      r.scans.size(), r.ground_truth.size(), statsJson(pointStats(r)), jsonNumber(r.generation_s));
  std::ofstream out(paths.json, std::ios::out | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot open '" + paths.json + "' for writing: " + std::strerror(errno));
  out << json;
  out.flush();
  if (!out) throw std::runtime_error("error while writing '" + paths.json + "'");
}

SimOutputPaths writeOutputs(const SimResult& result, const std::string& bag_path) {
  const SimOutputPaths paths = outputPaths(bag_path);
  const fs::path dir = fs::path(bag_path).parent_path();
  if (!dir.empty()) fs::create_directories(dir);
  writeBag(result, paths.bag);
  writeGroundTruthTum(result, paths.tum);
  writeSidecar(result, paths);
  return paths;
}

}  // namespace mrio::sim
