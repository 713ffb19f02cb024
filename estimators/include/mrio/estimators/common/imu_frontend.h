#pragma once
// IMU samples into the body frame, with the IMU's extrinsic (an IMU mounted rotated, e.g. a
// flight controller upside down, or off the body origin).
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "mrio/core/rig.h"
#include "mrio/core/types.h"

namespace mrio {

struct BodyImu {
  Timestamp t = 0;
  Eigen::Vector3d accel_b = Eigen::Vector3d::Zero();  ///< specific force at the body origin
  Eigen::Vector3d gyro_b = Eigen::Vector3d::Zero();
  bool has_orientation = false;
  Eigen::Quaterniond q_wb = Eigen::Quaterniond::Identity();  ///< AHRS attitude of the body
};

class ImuFrontend {
 public:
  explicit ImuFrontend(const Pose3& T_bi) : T_bi_(T_bi), R_bi_(T_bi.R()) {}
  /// The centripetal term of the lever arm is removed (the tangential one would need the
  /// differentiated gyro, too noisy to help at these lever arms).
  BodyImu toBody(const ImuSample& s) const {
    BodyImu b;
    b.t = s.t;
    b.gyro_b = R_bi_ * s.gyro_i;
    b.accel_b = R_bi_ * s.accel_i - b.gyro_b.cross(b.gyro_b.cross(T_bi_.p));
    b.has_orientation = s.has_orientation;
    if (s.has_orientation) b.q_wb = (s.q_wi * T_bi_.q.conjugate()).normalized();
    return b;
  }

 private:
  Pose3 T_bi_;
  Eigen::Matrix3d R_bi_;
};

}  // namespace mrio
