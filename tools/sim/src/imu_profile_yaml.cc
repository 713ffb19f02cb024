// Strict YAML loading of IMU profiles (kept apart so the physics needs only Eigen and mrio_core).
#include "mrio/config/yaml_reader.h"
#include "mrio/sim/imu_model.h"

namespace mrio::sim {

namespace {
ImuProfile parse(YamlSection root) {
  ImuProfile p;
  YamlReadVisitor v(root);
  visitOptions(v, p);
  root.finish();
  const std::string err = p.validate();
  if (!err.empty()) throw ConfigError(root.file() + ": " + err);
  return p;
}
}  // namespace

ImuProfile loadImuProfile(const std::string& path) { return parse(YamlSection::loadFile(path)); }
ImuProfile loadImuProfileFromString(const std::string& yaml, const std::string& name) {
  return parse(YamlSection::loadString(yaml, name));
}

}  // namespace mrio::sim
