#pragma once
// Shared runs for the simulator tests (each simulated once per test binary).
#include <string>

#include "mrio/sim/sim_io.h"
#include "mrio/sim/simulator.h"

namespace mrio::sim::testing {

inline std::string configPath(const std::string& name) {
  return std::string(MRIO_SOURCE_DIR) + "/config/" + name;
}

inline SimOptions baseOptions(const std::string& scenario, double scale, std::uint64_t seed = 7) {
  SimOptions o;
  o.scenario = scenario;
  o.duration_scale = scale;
  o.seed = seed;
  o.imu = loadImuProfile(configPath("imu_pixhawk.yaml"));
  o.rig = loadSimRig(configPath("rig_six_radar.yaml"));
  return o;
}

/// About 60 s of the tunnel loop (a third of a lap), noisy, six radars.
inline const SimResult& shortLoop() {
  static const SimResult r = simulate(baseOptions("tunnel_loop", 0.3));
  return r;
}

/// The same with exact sensors.
inline const SimResult& shortLoopNoiseFree() {
  static const SimResult r = [] {
    SimOptions o = baseOptions("tunnel_loop", 0.3);
    o.noise_free = true;
    return simulate(o);
  }();
  return r;
}

/// Exact sensors at the VN-100's 400 Hz.
inline const SimResult& shortLoopNoiseFree400Hz() {
  static const SimResult r = [] {
    SimOptions o = baseOptions("tunnel_loop", 0.3);
    o.imu = loadImuProfile(configPath("imu_vn100.yaml"));
    o.noise_free = true;
    return simulate(o);
  }();
  return r;
}

}  // namespace mrio::sim::testing
