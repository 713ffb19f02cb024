#pragma once
// One simulated run: scenario + rig + IMU profile + radar model -> time-stamped sensor data and
// ground truth, in memory (sim_io.h writes it as a ROS 1 bag, TUM ground truth and a JSON sidecar).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/trajectory.h"
#include "mrio/core/types.h"
#include "mrio/sim/imu_model.h"
#include "mrio/sim/radar_model.h"
#include "mrio/sim/scenario.h"

namespace mrio::sim {

struct SimRadar {
  std::string name;      ///< e.g. "front"
  std::string topic;     ///< e.g. /radar_front/points
  std::string frame_id;  ///< e.g. radar_front
  Pose3 T_br;
};

struct SimRig {
  std::string body_frame = "base_link";
  std::string imu_frame = "imu_link";
  Pose3 T_bi;
  std::vector<SimRadar> radars;
};

/// A barometer (sensor_msgs/FluidPressure at the body origin). Off by default: the paper's rig has none.
struct SimBaroOptions {
  bool enabled = false;
  double rate_hz = 50.0;
  double noise_m = 0.5;               ///< [m] white height noise per reading (MEMS: 0.1-1 m)
  double drift_m_per_sqrt_s = 0.005;  ///< [m/sqrt(s)] slow pressure wander, as a height random walk
  double site_pressure_pa = 95000.0;  ///< at the start (a mine some 500 m above sea level)
  std::string topic = "/baro";
};

struct SimOptions {
  std::string scenario = "tunnel_loop";
  std::uint64_t seed = 1;
  double duration_scale = 1.0;
  bool people = true;
  bool ghosts = true;       ///< multipath and mirror ghosts
  bool noise_free = false;  ///< exact radar and IMU (no noise, bias, quantisation, AHRS error)
  double ground_truth_rate_hz = 100.0;
  double bias_history_rate_hz = 10.0;
  std::string imu_topic = "/imu";
  std::string ground_truth_topic = "/ground_truth/pose";
  std::string world_frame = "odom";
  ImuProfile imu;
  RadarModelOptions radar;
  SimRig rig;
  SimBaroOptions baro;
  int threads = 0;  ///< radar threads; 0: hardware concurrency
};

struct SimResult {
  SimOptions options;
  Scenario scenario;
  Timestamp t0 = 0;  ///< stamp of t = 0
  double duration = 0.0;
  std::vector<ImuSample> imu;
  std::vector<SimScan> scans;            ///< all radars, in time order
  std::vector<PressureSample> pressure;  ///< barometer readings (empty unless options.baro.enabled)
  Trajectory ground_truth;               ///< T_wb
  std::vector<BiasSample> bias_history;
  std::vector<double> radar_phase;  ///< [s] first frame time of each radar
  double ahrs_yaw_offset = 0.0;
  double generation_s = 0.0;  ///< wall time of simulate()

  Timestamp stamp(double t_rel) const { return t0 + fromSeconds(t_rel); }
  /// True body state at a time since the start.
  BodyState state(double t_rel) const { return scenario.motion->state(t_rel); }
};

/// Throws std::invalid_argument on bad options.
SimResult simulate(const SimOptions& options);

/// Points-per-frame statistics of one radar (or all with radar = -1).
struct PointStats {
  std::size_t frames = 0, points = 0, empty_frames = 0;
  double mean = 0.0, p10 = 0.0, p50 = 0.0, p90 = 0.0, max = 0.0;
  std::size_t by_kind[4] = {0, 0, 0, 0};
};
PointStats pointStats(const SimResult& result, int radar = -1, double t_from = -1e300, double t_to = 1e300);

}  // namespace mrio::sim
