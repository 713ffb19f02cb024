#pragma once
// Files around the simulator: the rig (a run config), IMU profiles, and the outputs (ROS 1 bag,
// TUM ground truth of the body, JSON sidecar with the truth an estimator is not given).
#include <string>

#include "mrio/sim/simulator.h"

namespace mrio::sim {

/// Rig from a run-config YAML (`radars:` with T_br, `imu:` with frame_id and T_bi). Throws naming the file.
SimRig loadSimRig(const std::string& path);
/// Subset of the rig's radars: "" or "all"; "N" (the first N); or a comma list of names or 1-based
/// indices ("front,rear", "1,3", "R1,R5"). Throws std::invalid_argument naming the bad item.
SimRig selectRadars(const SimRig& rig, const std::string& spec);

/// A file shipped in config/: `name` itself if it exists, else $MRIO_CONFIG_DIR, the installed
/// share/mrio/config next to the executable, then the source tree. Throws listing the places tried.
std::string findConfigFile(const std::string& name);
/// "pixhawk" -> imu_pixhawk.yaml (searched as above), or a path to a profile.
ImuProfile loadNamedImuProfile(const std::string& name_or_path, std::string* resolved_path = nullptr);

struct SimOutputPaths {
  std::string bag, tum, json;
};
/// FILE.bag -> FILE.gt.tum and FILE.json.
SimOutputPaths outputPaths(const std::string& bag_path);

void writeBag(const SimResult& result, const std::string& path);
void writeGroundTruthTum(const SimResult& result, const std::string& path);
void writeSidecar(const SimResult& result, const SimOutputPaths& paths);
/// All three; returns the paths.
SimOutputPaths writeOutputs(const SimResult& result, const std::string& bag_path);

}  // namespace mrio::sim
