#pragma once
// Ground-truth motion of the robot: a centre-line curve defined by curvature and grade profiles,
// a route (forward and backward traversals of it, joined by on-the-spot pivots), a speed profile in
// time, floor rocking and vibration. Every quantity the sensors need (position, velocity,
// acceleration, attitude, angular rate and angular acceleration) is analytic, so the simulated IMU is
// exactly consistent with the ground truth.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <vector>

#include "mrio/sim/profile.h"

namespace mrio::sim {

/// A 3D curve parameterised by arc length u: heading psi(u) = psi0 + int kappa, grade angle gamma(u)
/// (positive uphill). Tangent t = (cos psi cos gamma, sin psi cos gamma, sin gamma); position is the
/// integral of t (tabulated, refined by Gauss-Legendre quadrature, ~1e-12 m).
class BaseCurve {
 public:
  /// `period` > 0 makes the curve closed with that length (its profiles must close it).
  BaseCurve(SmoothProfile curvature, SmoothProfile grade, double u_min, double u_max, double period = 0.0);

  struct Point {
    Eigen::Vector3d p, t, dt_du;  ///< position, unit tangent and its derivative
    Eigen::Vector3d left;         ///< horizontal unit normal to the left
    double yaw = 0.0, kappa = 0.0, dkappa = 0.0;
    double grade = 0.0, dgrade = 0.0, d2grade = 0.0;
  };
  Point eval(double u) const;
  Eigen::Vector3d position(double u) const;
  double yaw(double u) const;
  double gradeAngle(double u) const { return grade_.value(wrap(u)); }
  double curvature(double u) const { return kappa_.value(wrap(u)); }
  double uMin() const { return u_min_; }
  double uMax() const { return u_max_; }
  double period() const { return period_; }
  bool closed() const { return period_ > 0.0; }
  /// u folded into [0, period) on closed curves.
  double wrap(double u) const;

 private:
  Eigen::Vector3d tangent(double u) const;
  Eigen::Vector3d integrate(double a, double b) const;
  SmoothProfile kappa_, grade_;
  double u_min_, u_max_, period_, turn_per_period_ = 0.0, step_ = 0.25;
  std::vector<Eigen::Vector3d> table_;  // positions at u_min + k * step
};

/// One traversal of the base curve: route arc length s in [s0, s0 + length) maps to u = u0 + dir (s - s0).
struct RoutePiece {
  double s0 = 0.0, length = 0.0, u0 = 0.0;
  int dir = 1;
};

class Route {
 public:
  void add(double u0, double length, int dir);
  double length() const { return length_; }
  const std::vector<RoutePiece>& pieces() const { return pieces_; }
  const RoutePiece& pieceAt(double s) const;
  /// Base-curve station of route position s.
  double stationAt(double s) const;

 private:
  std::vector<RoutePiece> pieces_;
  double length_ = 0.0;
};

/// Small sinusoidal body motion: rocking over floor unevenness (function of route s, rad) and
/// vibration (function of time, scaled by speed and pivot rate; rad and m).
struct BodyWobble {
  SineSum roll_s, pitch_s;                   ///< rocking vs route arc length
  SineSum roll_t, pitch_t, yaw_t, bounce_t;  ///< vibration vs time
  double speed_ref = 0.6;                    ///< [m/s] vibration is at its nominal level at this speed
  double pivot_rate_ref = 0.5;               ///< [rad/s] ... and at this pivot rate
};

struct BodyState {
  double t = 0.0;  ///< [s] since the start of the run
  Eigen::Matrix3d R_wb = Eigen::Matrix3d::Identity();
  Eigen::Quaterniond q_wb = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();  ///< body origin in the world
  Eigen::Vector3d v_w = Eigen::Vector3d::Zero();
  Eigen::Vector3d a_w = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_b = Eigen::Vector3d::Zero();  ///< angular rate in the body frame
  Eigen::Vector3d alpha_b = Eigen::Vector3d::Zero();  ///< angular acceleration in the body frame
  double s = 0.0;                                     ///< route arc length
  double speed = 0.0;                                 ///< ds/dt
  double u = 0.0;                                     ///< base-curve station
  int dir = 1;

  /// Velocity and acceleration (world frame) of a point fixed in the body at p_b.
  Eigen::Vector3d pointVelocity(const Eigen::Vector3d& p_b) const { return v_w + R_wb * omega_b.cross(p_b); }
  Eigen::Vector3d pointAcceleration(const Eigen::Vector3d& p_b) const {
    return a_w + R_wb * (alpha_b.cross(p_b) + omega_b.cross(omega_b.cross(p_b)));
  }
};

class Motion {
 public:
  /// `speed`: route speed vs time; `pivot`: extra yaw vs time (on-the-spot turns, while speed is 0).
  Motion(std::shared_ptr<const BaseCurve> base, Route route, SmoothProfile speed, SmoothProfile pivot,
         BodyWobble wobble);
  BodyState state(double t) const;
  double duration() const { return speed_.end(); }
  const BaseCurve& base() const { return *base_; }
  const Route& route() const { return route_; }
  const SmoothProfile& speed() const { return speed_; }

 private:
  std::shared_ptr<const BaseCurve> base_;
  Route route_;
  SmoothProfile speed_, pivot_;
  BodyWobble wobble_;
};

}  // namespace mrio::sim
