#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "mrio/core/time.h"

namespace mrio {

/// One IMU sample in the IMU's own frame `i` (the rig's T_bi maps it into the body).
struct ImuSample {
  Timestamp t = 0;
  Eigen::Vector3d accel_i = Eigen::Vector3d::Zero();         ///< specific force [m/s^2]
  Eigen::Vector3d gyro_i = Eigen::Vector3d::Zero();          ///< angular rate [rad/s]
  bool has_orientation = false;                              ///< AHRS output present
  Eigen::Quaterniond q_wi = Eigen::Quaterniond::Identity();  ///< AHRS attitude of the IMU
};

/// One radar detection in the radar frame `r`.
struct RadarPoint {
  Eigen::Vector3d p_r = Eigen::Vector3d::Zero();  ///< position [m]
  double doppler = 0.0;                           ///< radial velocity [m/s], positive = moving away
  double intensity = 0.0;                         ///< SNR or intensity as the driver reports it
};

/// All detections of one radar frame.
struct RadarScan {
  Timestamp t = 0;   ///< measurement time (drivers add the configured radar time offset)
  int radar_id = 0;  ///< index into Rig::radars
  std::vector<RadarPoint> points;
  /// False when the source carried no intensity (SNR) field: point intensities are then 0, not a
  /// measurement, and intensity gates must not apply.
  bool has_intensity = true;
};

/// One barometer reading (static air pressure, as sensor_msgs/FluidPressure carries it).
struct PressureSample {
  Timestamp t = 0;
  double pressure_pa = 0.0;   ///< absolute pressure [Pa], finite and > 0
  double variance_pa2 = 0.0;  ///< its variance [Pa^2]; 0: unknown (the message's convention)
};

}  // namespace mrio
