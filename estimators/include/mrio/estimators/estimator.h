#pragma once
// The one estimator interface. Every estimator takes IMU samples and radar scans (and, if the
// input has them, barometer readings) in measurement-time order and yields timestamped states;
// callers never know which runs.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/stats.h"
#include "mrio/core/types.h"

namespace mrio {

/// Navigation state of the body at time t (see core/conventions.h for frames).
struct NavState {
  Timestamp t = 0;
  Eigen::Quaterniond q_wb = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_wb = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_w = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_b = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_b = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();      ///< accelerometer offset, body frame
  Eigen::Vector3d accel_bias_var = Eigen::Vector3d::Zero();  ///< its variance (diagonal)
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_corrected_b = Eigen::Vector3d::Zero();  ///< bias- and gravity-free accel
  bool is_static = false;
  bool has_radar_velocity = false;  ///< radar ego-velocity below was solved at this time
  Eigen::Vector3d radar_velocity_b = Eigen::Vector3d::Zero();
  Eigen::Matrix3d radar_velocity_cov = Eigen::Matrix3d::Zero();
};

/// One output of an estimator: the state and the radar points (body frame) used at that time.
struct EstimatorOutput {
  NavState state;
  std::vector<Eigen::Vector3f> inliers_b;
  bool smoothed = false;  ///< from a smoother (delayed), not the real-time filter
};

class Estimator {
 public:
  virtual ~Estimator() = default;
  virtual std::string name() const = 0;
  virtual void addImu(const ImuSample& imu) = 0;
  /// Scans of one time slot may arrive one radar at a time; the estimator groups them.
  virtual void addRadarScan(const RadarScan& scan) = 0;
  /// A barometer reading, in time order with the IMU samples and radar scans. Optional input:
  /// the default ignores it (estimators that fuse no barometer need not know it exists).
  virtual void addPressure(const PressureSample& pressure) { (void)pressure; }
  /// End of input: flush buffered slots and windows.
  virtual void finish() = 0;
  /// Outputs produced since the last call, in time order.
  virtual std::vector<EstimatorOutput> takeOutputs() = 0;
  virtual const RunStats& stats() const = 0;
  /// Human-readable notes for the run summary (initialisation used, discoveries, warnings).
  virtual std::vector<std::string> notes() const { return {}; }
  /// True for a smoother: it also emits delayed `smoothed` outputs besides the real-time ones.
  virtual bool emitsSmoothed() const { return false; }
};

}  // namespace mrio
