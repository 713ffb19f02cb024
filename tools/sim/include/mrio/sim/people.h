#pragma once
// Pedestrians walking along the tunnel: a few body scatterers (torso, head, swinging arms and legs)
// whose radar returns carry their own velocity, so ego-velocity estimators must reject them.
#include <Eigen/Core>
#include <vector>

#include "mrio/sim/rng.h"
#include "mrio/sim/tunnel.h"

namespace mrio::sim {

struct MovingPoint {
  Eigen::Vector3d p, v;  ///< world position and velocity
  double rcs_db = 0.0;
};

class Pedestrian {
 public:
  /// Walks at `speed` between stations u_lo and u_hi (turning at the ends), or round a closed tunnel
  /// in direction `dir`; `lateral` is the offset from the tunnel centre line (left positive).
  Pedestrian(double u_start, double u_lo, double u_hi, int dir, double speed, double lateral, Rng& rng);
  /// Body scatterers at time t.
  void points(const Tunnel& tunnel, double t, std::vector<MovingPoint>* out) const;
  double station(const Tunnel& tunnel, double t) const;

 private:
  Eigen::Vector3d pointAt(const Tunnel& tunnel, int k, double t) const;
  double u_start_, u_lo_, u_hi_, speed_, lateral_, gait_phase_, gait_hz_;
  int dir_;
};

}  // namespace mrio::sim
