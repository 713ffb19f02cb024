#pragma once
// MRIO frame and rotation conventions, written down once.
//
// Frames (REP-103): body `b` is x forward, y left, z up; world `w` is ENU with z up
// (the odometry frame: origin and yaw at the first pose); radar `r`, IMU `i`.
// Rotations: `R_ab` maps a vector from frame b into frame a, x_a = R_ab * x_b.
// Translations: `p_ab` is the origin of frame b expressed in frame a. `T_ab = (R_ab, p_ab)`.
// Quaternions are Hamilton (Eigen::Quaterniond), `q_ab` encodes `R_ab`.
// Attitude perturbations are on the right: R_wb <- R_wb * Exp(dtheta), dtheta in body frame.
// Velocities carry their frame: `v_w` world velocity of the body, `v_b = R_wb^T v_w`.
// IMU accel is specific force, a_i = R_wi^T (a_w - g_w) with g_w = (0, 0, -9.80665).
// Doppler: positive when the target moves away. For a static target at unit direction d_r
// (radar frame) seen by a radar moving with v_r (radar frame): v_doppler = -d_r . v_r,
// and v_r = R_br^T (v_b + omega_b x p_br).
// Time is int64 nanoseconds since an arbitrary epoch (`Timestamp`).
// Angles are radians; degrees only at the edges (options and fields named *_deg, reports).

#include <Eigen/Core>

namespace mrio {

constexpr double kGravity = 9.80665;
constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerDeg = kPi / 180.0;  ///< x_rad = x_deg * kRadPerDeg
constexpr double kDegPerRad = 180.0 / kPi;  ///< x_deg = x_rad * kDegPerRad
inline Eigen::Vector3d gravityWorld() { return {0.0, 0.0, -kGravity}; }

}  // namespace mrio
