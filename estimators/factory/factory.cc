#include "mrio/estimators/factory/factory.h"

#include <functional>
#include <map>
#include <stdexcept>

#include "mrio/estimators/window/mrio_window.h"

namespace mrio {

void visitOptions(OptionsVisitor& v, EstimatorSettings& s) {
  v.section("mrio_ekf", [&](OptionsVisitor& sub) { visitOptions(sub, s.mrio_ekf); });
  v.section("dead_reckoning", [&](OptionsVisitor& sub) { visitOptions(sub, s.dead_reckoning); });
  v.section("ekf_rio", [&](OptionsVisitor& sub) { visitOptions(sub, s.ekf_rio); });
  v.section("mrio_window", [&](OptionsVisitor& sub) { visitOptions(sub, s.mrio_window); });
}

std::string validate(const EstimatorSettings& s) {
  const std::pair<const char*, std::string> checks[] = {{"mrio_ekf", s.mrio_ekf.validate()},
                                                        {"dead_reckoning", s.dead_reckoning.validate()},
                                                        {"ekf_rio", s.ekf_rio.validate()},
                                                        {"mrio_window", s.mrio_window.validate()}};
  for (const auto& [section, error] : checks)
    if (!error.empty()) return std::string(section) + ": " + error;
  return "";
}

namespace {
using Maker = std::function<std::unique_ptr<Estimator>(const EstimatorSettings&, const Rig&)>;
struct Entry {
  Maker make;
  bool live = true;  ///< runs on streamed input; false: needs the whole recording first
};
const std::map<std::string, Entry>& registry() {
  static const std::map<std::string, Entry> entries = {
      {"mrio-ekf", {[](const EstimatorSettings& s, const Rig& rig) {
         return std::make_unique<MrioEkf>(s.mrio_ekf, rig);
       }}},
      {"dead-reckoning", {[](const EstimatorSettings& s, const Rig& rig) {
         return std::make_unique<RadarGyroDeadReckoning>(s.dead_reckoning, rig);
       }}},
      {"ekf-rio",
       {[](const EstimatorSettings& s, const Rig& rig) { return std::make_unique<EkfRio>(s.ekf_rio, rig); }}},
      {"mrio-window", {[](const EstimatorSettings& s, const Rig& rig) {
         return std::make_unique<MrioWindow>(s.mrio_window, rig);
       }}},
      // Offline smoothing of a recording: mrio-window's options, the whole run solved at its end.
      {"mrio-batch",
       {[](const EstimatorSettings& s, const Rig& rig) {
          WindowOptions o = s.mrio_window;
          o.batch = true;
          return std::make_unique<MrioWindow>(o, rig);
        },
        false}},
  };
  return entries;
}
}  // namespace

std::vector<std::string> availableEstimators() {
  std::vector<std::string> names;
  for (const auto& [name, e] : registry()) names.push_back(name);
  return names;
}

namespace {
const Entry& entry(const std::string& name) {
  const auto it = registry().find(name);
  if (it == registry().end()) {
    std::string list;
    for (const auto& n : availableEstimators()) list += (list.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown estimator '" + name + "' (available: " + list + ")");
  }
  return it->second;
}
}  // namespace

bool estimatorRunsLive(const std::string& name) { return entry(name).live; }

std::unique_ptr<Estimator> createEstimator(const std::string& name, const EstimatorSettings& settings,
                                           const Rig& rig) {
  return entry(name).make(settings, rig);
}

}  // namespace mrio
