#pragma once
// FMCW radar in the style of the TI IWR6843AOP with ti_mmwave_rospkg: static clutter removal,
// CFAR-like SNR detection with Swerling fluctuation (flicker), one detection per range-Doppler cell,
// random dropout and a point budget, range/angle/Doppler noise and Doppler quantisation, multipath
// ghosts near the robot, mirror ghosts behind walls and moving people.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "mrio/core/options_visitor.h"
#include "mrio/core/rig.h"
#include "mrio/core/types.h"
#include "mrio/sim/motion.h"
#include "mrio/sim/people.h"
#include "mrio/sim/rng.h"
#include "mrio/sim/tunnel.h"

namespace mrio::sim {

struct RadarModelOptions {
  double rate_hz = 10.0;
  double jitter_sigma_s = 0.0015;  ///< frame time jitter
  double fov_azimuth_deg = 60.0;   ///< full width
  double fov_elevation_deg = 60.0;
  double min_range = 0.3, max_range = 10.0;  ///< [m]
  double range_resolution = 0.047;           ///< [m] range bin
  double doppler_resolution = 0.1249;        ///< [m/s] Doppler bin (reported values are multiples of it)
  double range_sigma = 0.04;                 ///< [m]
  double azimuth_sigma_deg = 2.0;
  double elevation_sigma_deg = 5.0;
  double doppler_sigma = 0.03;      ///< [m/s], before quantisation
  double radar_constant_db = 52.0;  ///< SNR of a 0 dBsm target at 1 m on boresight
  double snr_threshold_db = 12.0;
  double dropout = 0.25;    ///< probability a detection is lost
  int max_points_min = 14;  ///< per-frame point budget drawn in [min, max]
  int max_points_max = 28;
  double multipath_rate = 0.8;  ///< ghosts < 1 m per frame while moving
  double mirror_rate = 0.6;     ///< mirror images behind walls per frame while moving
  bool noise_free = false;      ///< exact positions and Doppler (no noise, no quantisation)
};
void visitOptions(OptionsVisitor& v, RadarModelOptions& o);
/// Empty when valid, else what is wrong.
std::string validateRadarModel(const RadarModelOptions& o);
/// Strict YAML (keys as in visitOptions; missing keys keep their defaults). Throws naming file and key.
RadarModelOptions loadRadarModel(const std::string& path);
RadarModelOptions loadRadarModelFromString(const std::string& yaml, const std::string& name);

enum class PointKind : std::uint8_t { kStatic = 0, kPerson = 1, kMultipath = 2, kMirror = 3 };
const char* pointKindName(PointKind k);

struct SimScan {
  Timestamp t = 0;     ///< measurement time (= header stamp)
  double t_rel = 0.0;  ///< [s] since the start of the run
  int radar = 0;       ///< index into the simulated rig
  std::vector<RadarPoint> points;
  std::vector<PointKind> kinds;  ///< ground-truth label of each point
};

class RadarSimulator {
 public:
  RadarSimulator(const RadarModelOptions& options, const Pose3& T_br, Rng rng);
  /// One frame at the body state `st` (the true state at the measurement time).
  void scan(const BodyState& st, const Tunnel& tunnel, const std::vector<Pedestrian>& people, SimScan* out);

 private:
  struct Candidate {
    Eigen::Vector3d p_r;  ///< true position, radar frame
    Eigen::Vector3d p_w;
    double range = 0.0, doppler = 0.0, snr_db = 0.0;
    PointKind kind = PointKind::kStatic;
    long long rbin = 0, dbin = 0;
  };
  bool inFov(const Eigen::Vector3d& p_r, double* az, double* el) const;
  double gainDb(double az, double el) const;

  RadarModelOptions o_;
  Pose3 T_br_;
  Rng rng_;
  double tan_az_, tan_el_, half_az_, half_el_;
  std::vector<Candidate> cands_;
  std::vector<MovingPoint> movers_;
};

}  // namespace mrio::sim
