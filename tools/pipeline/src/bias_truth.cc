#include "mrio/pipeline/bias_truth.h"

#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace mrio {

namespace {
Eigen::Vector3d vec3(const YAML::Node& n) {
  return {n[0].as<double>(), n[1].as<double>(), n[2].as<double>()};
}

Eigen::Vector3d interpolate(const std::vector<double>& t, const std::vector<Eigen::Vector3d>& v, double x) {
  if (x <= t.front()) return v.front();
  if (x >= t.back()) return v.back();
  const std::size_t j = static_cast<std::size_t>(std::upper_bound(t.begin(), t.end(), x) - t.begin());
  const double s = (x - t[j - 1]) / (t[j] - t[j - 1]);
  return (1.0 - s) * v[j - 1] + s * v[j];
}

Eigen::Matrix3d rotationXyzw(const YAML::Node& q) {
  return Eigen::Quaterniond(q[3].as<double>(), q[0].as<double>(), q[1].as<double>(), q[2].as<double>())
      .normalized()
      .toRotationMatrix();
}

// The bias_history arrays (time under `time_key`, accel, gyro) into `out`; "" or what is wrong.
std::string readHistory(const YAML::Node& h, const char* time_key, TrueBiasHistory* out) {
  const YAML::Node t = h[time_key], a = h["accel"], g = h["gyro"];
  if (!t.IsSequence() || a.size() != t.size() || g.size() != t.size() || t.size() < 2)
    return "bias_history arrays missing or of different lengths";
  for (std::size_t i = 0; i < t.size(); ++i) {
    out->t_s.push_back(t[i].as<double>());
    out->accel_i.push_back(vec3(a[i]));
    out->gyro_i.push_back(vec3(g[i]));
    if (i > 0 && !(out->t_s[i] > out->t_s[i - 1]))
      return std::string("bias_history.") + time_key + " not increasing";
  }
  return "";
}

// tools/scripts/independent_sim.py's X.truth.json: bias_history {t_rel, accel, gyro} in imu_link
// from t0 [s], the IMU's pose in extrinsics.imu_link.
template <typename Fail>
std::optional<TrueBiasHistory> readSecondSimulator(const YAML::Node& root, const Fail& fail) {
  if (!root["t0"]) return fail("bias_history without t0");
  TrueBiasHistory out;
  out.t0 = fromSeconds(root["t0"].as<double>());
  if (const std::string why = readHistory(root["bias_history"], "t_rel", &out); !why.empty())
    return fail(why);
  const YAML::Node ext = root["extrinsics"];
  const YAML::Node imu = ext && ext.IsMap() ? ext["imu_link"] : YAML::Node();
  const YAML::Node q = imu && imu.IsMap() ? imu["rotation_xyzw"] : YAML::Node();
  if (!q || !q.IsSequence() || q.size() != 4) return fail("no extrinsics.imu_link.rotation_xyzw");
  out.R_bi = rotationXyzw(q);
  return out;
}
}  // namespace

std::optional<TrueBiasHistory> readSimSidecar(const std::string& json_path, std::string* error) {
  std::ifstream in(json_path);
  if (!in) {
    if (error) *error = json_path + ": cannot open";
    return std::nullopt;
  }
  std::stringstream text;
  text << in.rdbuf();
  return readSimSidecarText(text.str(), json_path, error);
}

std::optional<TrueBiasHistory> readSimSidecarText(const std::string& text, const std::string& name,
                                                  std::string* error) {
  const auto fail = [&](const std::string& why) -> std::optional<TrueBiasHistory> {
    if (error) *error = name + ": " + why;
    return std::nullopt;
  };
  YAML::Node root;
  try {
    root = YAML::Load(text);  // JSON is YAML
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  try {
    if (root["bias_history"] && root["bias_history"]["t_rel"]) return readSecondSimulator(root, fail);
    const YAML::Node h = root["bias_history"];
    if (!h || !root["t0_ns"]) return fail("no bias_history / t0_ns (not an `mrio sim` sidecar)");
    if (h["frame"].as<std::string>() != "imu") return fail("bias_history.frame is not imu");
    TrueBiasHistory out;
    out.t0 = root["t0_ns"].as<std::int64_t>();
    if (const std::string why = readHistory(h, "t_s", &out); !why.empty()) return fail(why);
    const YAML::Node q = root["rig"]["imu"]["T_bi"]["rotation_xyzw"];
    if (q && q.IsSequence() && q.size() == 4) out.R_bi = rotationXyzw(q);
    return out;
  } catch (const YAML::Exception& e) {
    return fail(std::string("unexpected content: ") + e.what());
  }
}

std::optional<BiasErrors> biasErrors(const std::string& bias_csv, const TrueBiasHistory& truth,
                                     double after_s) {
  std::ifstream in(bias_csv);
  if (!in) return std::nullopt;
  std::string line;
  std::getline(in, line);  // header: t,bax,bay,baz,sigma_bax,sigma_bay,sigma_baz,bgx,bgy,bgz
  double sum_a = 0.0, sum_g = 0.0;
  int n = 0, line_no = 1;
  const double t0 = toSeconds(truth.t0);
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> v;
    try {
      while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
    } catch (const std::exception&) {
      throw std::runtime_error(bias_csv + ":" + std::to_string(line_no) + ": not a number in '" + line + "'");
    }
    if (v.size() != 10)
      throw std::runtime_error(bias_csv + ":" + std::to_string(line_no) + ": expected 10 columns, got " +
                               std::to_string(v.size()));
    const double t = v[0] - t0;
    if (t < after_s) continue;
    const Eigen::Vector3d ba(v[1], v[2], v[3]), bg(v[7], v[8], v[9]);
    sum_a += (ba - truth.R_bi * interpolate(truth.t_s, truth.accel_i, t)).squaredNorm();
    sum_g += (bg - truth.R_bi * interpolate(truth.t_s, truth.gyro_i, t)).squaredNorm();
    ++n;
  }
  if (n == 0) return std::nullopt;
  return BiasErrors{std::sqrt(sum_a / n), std::sqrt(sum_g / n), n};
}

}  // namespace mrio
