#include "mrio/estimators/factory/factory.h"

#include <functional>
#include <map>
#include <stdexcept>

namespace mrio {

void visitOptions(OptionsVisitor& v, EstimatorSettings& s) {
  v.section("mrio_ekf", [&](OptionsVisitor& sub) { visitOptions(sub, s.mrio_ekf); });
  v.section("dead_reckoning", [&](OptionsVisitor& sub) { visitOptions(sub, s.dead_reckoning); });
}

namespace {
using Maker = std::function<std::unique_ptr<Estimator>(const EstimatorSettings&, const Rig&)>;
const std::map<std::string, Maker>& registry() {
  static const std::map<std::string, Maker> makers = {
      {"mrio-ekf",
       [](const EstimatorSettings& s, const Rig& rig) { return std::make_unique<MrioEkf>(s.mrio_ekf, rig); }},
      {"dead-reckoning",
       [](const EstimatorSettings& s, const Rig& rig) {
         return std::make_unique<RadarGyroDeadReckoning>(s.dead_reckoning, rig);
       }},
  };
  return makers;
}
}  // namespace

std::vector<std::string> availableEstimators() {
  std::vector<std::string> names;
  for (const auto& [name, maker] : registry()) names.push_back(name);
  return names;
}

std::unique_ptr<Estimator> createEstimator(const std::string& name, const EstimatorSettings& settings,
                                           const Rig& rig) {
  const auto it = registry().find(name);
  if (it == registry().end()) {
    std::string list;
    for (const auto& n : availableEstimators()) list += (list.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown estimator '" + name + "' (available: " + list + ")");
  }
  return it->second(settings, rig);
}

}  // namespace mrio
