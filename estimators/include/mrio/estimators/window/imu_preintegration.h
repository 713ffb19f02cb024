#pragma once
// On-manifold IMU preintegration between two window slots (Forster et al., TRO 2017), with the
// Jacobians of the preintegrated terms with respect to the biases for first-order correction.
// Frames per core/conventions.h: body samples (specific force at the body origin, body rate),
// right perturbations, tangent order [dtheta, dv, dp].
#include <Eigen/Core>
#include <vector>

#include "mrio/core/time.h"

namespace mrio {

struct ImuNoise {
  double accel_noise = 0.02;      ///< [m/s^2/sqrt(Hz)]
  double gyro_noise = 5e-4;       ///< [rad/s/sqrt(Hz)]
  double accel_bias_walk = 2e-3;  ///< [m/s^3/sqrt(Hz)]
  double gyro_bias_walk = 2e-5;   ///< [rad/s^2/sqrt(Hz)]
};

class ImuPreintegration {
 public:
  using Vec3 = Eigen::Vector3d;
  using Mat3 = Eigen::Matrix3d;
  using Mat9 = Eigen::Matrix<double, 9, 9>;
  struct Sample {
    double dt;  ///< [s] length of the step this (averaged) sample covers
    Vec3 accel_b, gyro_b;
  };

  ImuPreintegration(const ImuNoise& noise, const Vec3& accel_bias, const Vec3& gyro_bias)
      : noise_(noise), b_a_(accel_bias), b_g_(gyro_bias) {}

  /// One step of length dt with body specific force and rate (raw, the biases are removed here).
  void integrate(double dt, const Vec3& accel_b, const Vec3& gyro_b);
  /// Integrates again from the stored samples about new linearisation biases.
  void reintegrate(const Vec3& accel_bias, const Vec3& gyro_bias);

  double dt() const { return dt_; }
  const Mat3& dR() const { return dR_; }
  const Vec3& dv() const { return dv_; }
  const Vec3& dp() const { return dp_; }
  const Mat9& covariance() const { return cov_; }
  const Vec3& accelBias() const { return b_a_; }  ///< linearisation point
  const Vec3& gyroBias() const { return b_g_; }
  const Mat3& dR_dbg() const { return dR_dbg_; }
  const Mat3& dv_dba() const { return dv_dba_; }
  const Mat3& dv_dbg() const { return dv_dbg_; }
  const Mat3& dp_dba() const { return dp_dba_; }
  const Mat3& dp_dbg() const { return dp_dbg_; }
  const ImuNoise& noise() const { return noise_; }
  const std::vector<Sample>& samples() const { return samples_; }

  /// Preintegrated terms corrected to first order for biases (b_a, b_g).
  Mat3 correctedDR(const Vec3& gyro_bias) const;
  Vec3 correctedDv(const Vec3& accel_bias, const Vec3& gyro_bias) const;
  Vec3 correctedDp(const Vec3& accel_bias, const Vec3& gyro_bias) const;

  /// Predicts the state at the end from the state at the start (gravity per conventions.h).
  void predict(const Mat3& R_wb_i, const Vec3& p_w_i, const Vec3& v_w_i, const Vec3& accel_bias,
               const Vec3& gyro_bias, Mat3* R_wb_j, Vec3* p_w_j, Vec3* v_w_j) const;

 private:
  void reset();
  void step(const Sample& s);

  ImuNoise noise_;
  Vec3 b_a_, b_g_;
  std::vector<Sample> samples_;
  double dt_ = 0.0;
  Mat3 dR_ = Mat3::Identity();
  Vec3 dv_ = Vec3::Zero(), dp_ = Vec3::Zero();
  Mat9 cov_ = Mat9::Zero();
  Mat3 dR_dbg_ = Mat3::Zero(), dv_dba_ = Mat3::Zero(), dv_dbg_ = Mat3::Zero();
  Mat3 dp_dba_ = Mat3::Zero(), dp_dbg_ = Mat3::Zero();
};

}  // namespace mrio
