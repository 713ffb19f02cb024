// Strict YAML loading of IMU profiles and radar models (kept apart so the physics needs only Eigen
// and mrio_core).
#include "mrio/config/yaml_reader.h"
#include "mrio/sim/imu_model.h"
#include "mrio/sim/radar_model.h"

namespace mrio::sim {

namespace {
/// Every key known (visitOptions), then the struct's own validation; errors name the file.
template <typename Options, typename Validate>
Options parse(YamlSection root, Validate validate) {
  Options o;
  YamlReadVisitor v(root);
  visitOptions(v, o);
  root.finish();
  const std::string err = validate(o);
  if (!err.empty()) throw ConfigError(root.file() + ": " + err);
  return o;
}
std::string validateProfile(const ImuProfile& p) { return p.validate(); }
}  // namespace

ImuProfile loadImuProfile(const std::string& path) {
  return parse<ImuProfile>(YamlSection::loadFile(path), validateProfile);
}
ImuProfile loadImuProfileFromString(const std::string& yaml, const std::string& name) {
  return parse<ImuProfile>(YamlSection::loadString(yaml, name), validateProfile);
}

RadarModelOptions loadRadarModel(const std::string& path) {
  return parse<RadarModelOptions>(YamlSection::loadFile(path), validateRadarModel);
}
RadarModelOptions loadRadarModelFromString(const std::string& yaml, const std::string& name) {
  return parse<RadarModelOptions>(YamlSection::loadString(yaml, name), validateRadarModel);
}

}  // namespace mrio::sim
