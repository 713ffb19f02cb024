#pragma once
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "mrio/core/time.h"

namespace mrio {

/// Rigid transform T_ab = (R_ab, p_ab), see conventions.h.
struct Pose3 {
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();

  Eigen::Matrix3d R() const { return q.toRotationMatrix(); }
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return q * x + p; }
  Pose3 operator*(const Pose3& o) const { return {(q * o.q).normalized(), q * o.p + p}; }
  Pose3 inverse() const {
    const Eigen::Quaterniond qi = q.conjugate();
    return {qi, -(qi * p)};
  }
};

/// Sensing-radius and quality gates applied to one radar's points before ego-velocity.
struct RadarFilter {
  double inner_radius = 0.3;   ///< [m] closer points are multipath clutter near the robot
  double outer_radius = 10.0;  ///< [m] farther points are beyond the usable range
  double z_min = -1e9;         ///< [m] optional body-frame z band
  double z_max = 1e9;
  double min_intensity = -1e9;    ///< SNR/intensity threshold
  double max_abs_doppler = 10.0;  ///< [m/s] beyond the radar's unambiguous Doppler
};

struct RadarExtrinsic {
  std::string name;      ///< human name, e.g. "front"
  std::string topic;     ///< ROS topic of its PointCloud2
  std::string frame_id;  ///< its frame in /tf_static
  Pose3 T_br;            ///< radar pose in the body frame
  RadarFilter filter;
  Timestamp time_offset = 0;  ///< added to the message stamp to get measurement time
};

/// Sensor rig: where every sensor sits on the body.
struct Rig {
  Pose3 T_bi;  ///< IMU pose in the body frame
  std::vector<RadarExtrinsic> radars;
};

}  // namespace mrio
