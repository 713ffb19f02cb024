#include "mrio/sim/people.h"

#include <cmath>

namespace mrio::sim {

namespace {

// Body points: forward, left, up offsets [m], swing amplitude along the walk [m], swing phase, rcs [dBsm].
struct BodyPoint {
  double f, l, z, swing, phase, rcs_db;
};
constexpr BodyPoint kBody[] = {
    {0.0, 0.0, 1.15, 0.0, 0.0, -2.0},      // torso
    {0.0, 0.0, 1.62, 0.0, 0.0, -10.0},     // head
    {0.0, 0.12, 0.45, 0.30, 0.0, -8.0},    // left leg
    {0.0, -0.12, 0.45, 0.30, M_PI, -8.0},  // right leg
    {0.0, 0.24, 1.05, 0.18, M_PI, -11.0},  // left arm
    {0.0, -0.24, 1.05, 0.18, 0.0, -11.0},  // right arm
};
constexpr int kBodyPoints = sizeof(kBody) / sizeof(kBody[0]);

}  // namespace

Pedestrian::Pedestrian(double u_start, double u_lo, double u_hi, int dir, double speed, double lateral,
                       Rng& rng)
    : u_start_(u_start),
      u_lo_(u_lo),
      u_hi_(u_hi),
      speed_(speed),
      lateral_(lateral),
      gait_phase_(rng.uniform(0.0, 2.0 * M_PI)),
      gait_hz_(0.8 * speed + rng.uniform(-0.05, 0.05)),
      dir_(dir >= 0 ? 1 : -1) {}

double Pedestrian::station(const Tunnel& tunnel, double t) const {
  if (tunnel.closed()) return u_start_ + dir_ * speed_ * t;
  // Back and forth between u_lo and u_hi.
  const double len = u_hi_ - u_lo_;
  double x = (u_start_ - u_lo_) + (dir_ > 0 ? 0.0 : 2.0 * len - 2.0 * (u_start_ - u_lo_)) + speed_ * t;
  x = std::fmod(x, 2.0 * len);
  return x < len ? u_lo_ + x : u_hi_ - (x - len);
}

Eigen::Vector3d Pedestrian::pointAt(const Tunnel& tunnel, int k, double t) const {
  const double u = station(tunnel, t);
  const double h = 1e-3;
  const double heading = station(tunnel, t + h) >= station(tunnel, t - h) ? 1.0 : -1.0;
  const Tunnel::Section s = tunnel.section(u);
  const BodyPoint& b = kBody[k];
  const double swing = b.swing * std::sin(2.0 * M_PI * gait_hz_ * t + gait_phase_ + b.phase);
  const Eigen::Vector3d fwd = heading * s.e1;
  const Eigen::Vector3d left = heading * s.e2;
  return s.floor_centre + lateral_ * s.e2 + (b.f + swing) * fwd + b.l * left + b.z * s.e3;
}

void Pedestrian::points(const Tunnel& tunnel, double t, std::vector<MovingPoint>* out) const {
  const double h = 1e-3;
  for (int k = 0; k < kBodyPoints; ++k) {
    MovingPoint m;
    m.p = pointAt(tunnel, k, t);
    m.v = (pointAt(tunnel, k, t + h) - pointAt(tunnel, k, t - h)) / (2.0 * h);
    m.rcs_db = kBody[k].rcs_db;
    out->push_back(m);
  }
}

}  // namespace mrio::sim
