#pragma once
// The simulated worlds: `tunnel_loop` (the paper's ~100 m rounded loop with a gentle grade),
// `slope` (a steep ramp driven up and back down with a pivot turn at the top) and `long` (a >= 300 m
// meandering drive). Geometry, speeds, stops and people vary with the seed.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mrio/sim/motion.h"
#include "mrio/sim/people.h"
#include "mrio/sim/tunnel.h"

namespace mrio::sim {

struct Interval {
  double begin = 0.0, end = 0.0;  ///< [s] since the start of the run
};

struct ScenarioOptions {
  std::string name = "tunnel_loop";
  std::uint64_t seed = 1;
  double duration_scale = 1.0;  ///< scales the distance driven (laps, round trips, length)
  bool people = true;
};

struct Scenario {
  std::string name;
  std::string description;
  std::shared_ptr<const BaseCurve> base;
  std::shared_ptr<const Motion> motion;
  std::shared_ptr<const Tunnel> tunnel;
  std::vector<Pedestrian> people;
  std::vector<Interval> standstills;  ///< at rest, including the initial and final ones
  std::vector<Interval> pivots;       ///< turning on the spot
  double motion_start = 0.0;          ///< [s] when the robot starts to move
  double path_length = 0.0;           ///< [m] route length
  double duration() const { return motion->duration(); }
};

const std::vector<std::string>& scenarioNames();
/// Throws std::invalid_argument for an unknown name or a bad scale.
Scenario makeScenario(const ScenarioOptions& options);

// Motion planning, exposed for tests.
struct SpeedSection {
  double s0 = 0.0, s1 = 0.0, v = 0.0;  ///< route interval and cruise speed
};
struct Stop {
  double s = 0.0;      ///< route position
  double hold = 0.0;   ///< [s] standstill
  double pivot = 0.0;  ///< [rad] on-the-spot turn during the standstill (0: none)
};
struct MotionPlan {
  SmoothProfile speed, pivot;
  std::vector<Interval> standstills;
  std::vector<Interval> pivots;
  double motion_start = 0.0;
};
/// Speed profile with smooth (septic) ramps limited to `a_max`, cruising at each section's speed
/// and stopping at every stop and at the end of the route.
MotionPlan planMotion(double route_length, const std::vector<SpeedSection>& sections, std::vector<Stop> stops,
                      double start_hold, double end_hold, double a_max);

}  // namespace mrio::sim
