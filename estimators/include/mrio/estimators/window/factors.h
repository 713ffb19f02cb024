#pragma once
// Cost functions of the window smoother. Parameter blocks per slot: the pose (PoseManifold,
// ambient 7 / tangent 6) and the speed-bias block [v_w, b_a, b_g] (Euclidean, 9). Every Jacobian
// is analytic in the tangent space and lifted with PoseManifold::minusJacobian; each one has a
// numeric-difference test (test/estimators/test_window_factors.cc).
#include <ceres/cost_function.h>
#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "mrio/estimators/window/imu_preintegration.h"

namespace mrio {

constexpr int kPoseSize = 7;
constexpr int kSpeedBiasSize = 9;  ///< [v_w (3), b_a (3), b_g (3)]

/// Robust loss applied per residual row inside a cost function (Ceres applies its LossFunction
/// to a whole block). The row r becomes sign(r) sqrt(rho(r^2)) and its Jacobian row
/// rho'(r^2) sqrt(r^2 / rho(r^2)) J, which keeps the cost and its gradient exact.
struct RowLoss {
  enum class Kind { kNone, kHuber, kCauchy };
  Kind kind = Kind::kCauchy;
  double scale = 1.0;  ///< in units of the whitened residual
                       /// Returns the robust residual and writes the Jacobian row factor.
  double apply(double r, double* jacobian_factor) const;
  /// rho'(r^2): the weight of the row in iteratively reweighted least squares.
  double weight(double r) const;
};
RowLoss::Kind rowLossFromString(const std::string& name);  ///< none | huber | cauchy, throws otherwise

/// IMU preintegration between slots i and j plus the bias random walk.
/// Residual [r_theta, r_v, r_p, r_ba, r_bg], whitened with the preintegration covariance.
/// Blocks: pose_i, speed_bias_i, pose_j, speed_bias_j.
class ImuFactor : public ceres::SizedCostFunction<15, kPoseSize, kSpeedBiasSize, kPoseSize, kSpeedBiasSize> {
 public:
  /// `accel_bias_walk_rows`: false when an AccelBiasRateFactor models the accelerometer bias's
  /// evolution instead (those three rows are then zero).
  explicit ImuFactor(const ImuPreintegration& preintegration, bool accel_bias_walk_rows = true);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  const ImuPreintegration& pre_;
  Eigen::Matrix<double, 15, 15> sqrt_info_;
};

/// The Doppler of every point of one radar scan (one residual row per point):
///   r = (v_d + h^T (R_wb^T v_w + dv_b + (omega_m - b_g) x p_br)) / sigma,  h = R_br d_r
/// with d_r the point's unit direction in the radar frame, omega_m the raw gyro (body) at the scan
/// and dv_b the body-velocity change from the slot's time to the scan's (motion compensation).
/// Blocks: pose, speed_bias of the slot; `calibrated`: also the radar's rotation correction phi (3),
/// the body-frame rotation from the configured radar frame to the true one (R_br = Exp(phi) R_br0),
/// so every direction becomes h = Exp(phi) h0.
class DopplerScanFactor : public ceres::CostFunction {
 public:
  struct Point {
    Eigen::Vector3d h_b;                               ///< unit direction in the body frame (R_br d_r)
    double doppler;                                    ///< [m/s] positive away
    Eigen::Vector3d t_az_b = Eigen::Vector3d::Zero();  ///< body-frame unit tangents of the radar's
    Eigen::Vector3d t_el_b = Eigen::Vector3d::Zero();  ///< azimuth and elevation at the point
    double bin = 0.0;               ///< [m/s] Doppler quantisation of its scan (0: not quantised)
    bool zero_bin_removed = false;  ///< the radar's clutter removal empties the zero bin
  };
  DopplerScanFactor(std::vector<Point> points, const Eigen::Vector3d& p_br, const Eigen::Vector3d& omega_m_b,
                    const Eigen::Vector3d& velocity_offset_b, double sigma, const RowLoss& loss,
                    bool calibrated = false);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  std::vector<Point> points_;
  Eigen::Vector3d p_br_, omega_m_b_, velocity_offset_b_;
  std::vector<double> offset_;              ///< v_d + h^T (dv_b + omega_m x p_br) per point
  std::vector<Eigen::Vector3d> h_cross_p_;  ///< h x p_br per point (b_g Jacobian row)
  double inv_sigma_;
  RowLoss loss_;
  bool calibrated_;
};

/// All Doppler rows of one slot compressed: every row is linear in x = [R_wb^T v_w; b_g],
///   r_k = (c_k + a_k^T x) / sigma,
/// so with the robust weights w_k = rho'(r_k^2) taken at a linearisation point (iteratively
/// reweighted least squares), sum_k w_k r_k^2 = ||U x + d||^2 + const exactly, with U^T U =
/// sum w a a^T / sigma^2. Same minimiser and gradient as the per-point rows at that point, a
/// fraction of the Jacobian rows; the weights are refreshed at every window solve. Scans whose
/// radar's rotation is calibrated add that rotation phi (3 per radar) to x, linearised there too;
/// as a scan observes its radar's velocity only, that information has rank <= 3 per scan, and the
/// factor keeps one row per observed direction (6 rows without rotations).
/// Blocks: pose, speed_bias of the slot, then the calibrated radars' rotations (Scan::rotation_block).
class SlotDopplerFactor : public ceres::CostFunction {
 public:
  struct Scan {
    const std::vector<DopplerScanFactor::Point>* points;
    Eigen::Vector3d p_br, omega_m_b, velocity_offset_b;
    /// >= 0: the radar's rotation is calibrated; which of the factor's rotation blocks it is (the
    /// blocks are numbered 0..m-1 after pose and speed_bias), and its value to linearise at.
    int rotation_block = -1;
    Eigen::Vector3d rotation = Eigen::Vector3d::Zero();
  };
  /// What the compression corrects for, at the linearisation point: the angle noise of the
  /// directions (errors in variables: least squares on noisy unit directions overestimates speed
  /// by ~(sa^2 + se^2) / 2) and binned Doppler values (each replaced by its conditional mean in
  /// its bin given the prediction: the E-step of an EM solve that the window's solves iterate).
  struct Model {
    double sigma = 0.1;            ///< [m/s] per-point residual noise
    double azimuth_sigma = 0.0;    ///< [rad] 0: no errors-in-variables correction
    double elevation_sigma = 0.0;  ///< [rad]
    double bin_sigma = 0.03;       ///< [m/s] Doppler noise before rounding
  };
  /// Weights and corrections from the state (pose, speed_bias).
  SlotDopplerFactor(const std::vector<Scan>& scans, const double* pose, const double* speed_bias,
                    const Model& model, const RowLoss& loss);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;
  /// How many directions of [u; b_g; rotations] the rows observe.
  int rank() const;

 private:
  Eigen::MatrixXd U_;  ///< rows x (6 + 3 m)
  Eigen::VectorXd d_;
};

/// Gravity direction in the body frame: r = (R_wb^T e_z - up_b) / sigma. Roll and pitch only
/// (its information about yaw is zero), from an AHRS or an initial levelling. Block: pose.
class GravityDirectionFactor : public ceres::SizedCostFunction<3, kPoseSize> {
 public:
  GravityDirectionFactor(const Eigen::Vector3d& up_b, double sigma) : up_b_(up_b), inv_sigma_(1.0 / sigma) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Vector3d up_b_;
  double inv_sigma_;
};

/// Barometric height: r = (p_w.z + b_h - z) / sigma, b_h the barometer's offset. Blocks: pose, b_h.
class HeightFactor : public ceres::SizedCostFunction<1, kPoseSize, 1> {
 public:
  HeightFactor(double z, double sigma) : z_(z), inv_sigma_(1.0 / sigma) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  double z_;
  double inv_sigma_;
};

/// A scalar random walk between slots i, j: r = (x_j - x_i) / (q sqrt(dt)) (the barometer's offset).
/// Blocks: x_i, x_j.
class ScalarWalkFactor : public ceres::SizedCostFunction<1, 1, 1> {
 public:
  ScalarWalkFactor(double dt, double walk) : inv_sigma_(1.0 / (walk * std::sqrt(dt))) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  double inv_sigma_;
};

/// Body-frame velocity: r = L (R_wb^T v_w - v_b), L the square root of the information. A standstill
/// is v_b = 0; the start of the run is the front end's v_b. Blocks: pose, speed_bias.
class BodyVelocityFactor : public ceres::SizedCostFunction<3, kPoseSize, kSpeedBiasSize> {
 public:
  BodyVelocityFactor(const Eigen::Vector3d& v_b, const Eigen::Matrix3d& sqrt_info)
      : v_b_(v_b), L_(sqrt_info) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Vector3d v_b_;
  Eigen::Matrix3d L_;
};

/// Biases: r = L ([b_a; b_g] - b0). A standstill's mean gyro is a gyro-bias measurement (zero rows
/// for the accelerometer part); the start of the run is the front end's bias. Block: speed_bias.
class BiasFactor : public ceres::SizedCostFunction<6, kSpeedBiasSize> {
 public:
  BiasFactor(const Eigen::Matrix<double, 6, 1>& b0, const Eigen::Matrix<double, 6, 6>& sqrt_info)
      : b0_(b0), L_(sqrt_info) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Matrix<double, 6, 1> b0_;
  Eigen::Matrix<double, 6, 6> L_;
};

/// Accelerometer bias with a rate (thermal drift is a ramp, not a random walk): between slots i, j
///   r = [(b_a,j - b_a,i - rate_i dt) / (q_b sqrt(dt)); (rate_j - rate_i) / (q_r sqrt(dt))].
/// Blocks: speed_bias_i, rate_i, speed_bias_j, rate_j.
class AccelBiasRateFactor : public ceres::SizedCostFunction<6, kSpeedBiasSize, 3, kSpeedBiasSize, 3> {
 public:
  AccelBiasRateFactor(double dt, double bias_walk, double rate_walk);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  double dt_, inv_sigma_b_, inv_sigma_r_;
};

/// Gauge: holds the oldest slot's position and yaw, the four directions nothing in the window
/// observes. r = [(p - p0) / sigma_p; e_z^T Log(R_wb R0^T) / sigma_yaw]. Block: pose.
class GaugeFactor : public ceres::SizedCostFunction<4, kPoseSize> {
 public:
  GaugeFactor(const double* pose0, double sigma_p, double sigma_yaw);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Quaterniond q0_;
  Eigen::Vector3d p0_;
  double inv_sigma_p_, inv_sigma_yaw_;
};

/// A linear prior r = r0 + J (x [-] x0) over pose / speed-bias blocks, J and x0 fixed (first
/// estimates): the marginalisation prior. Blocks: as given by `block_is_pose`.
class LinearPriorFactor : public ceres::CostFunction {
 public:
  LinearPriorFactor(const Eigen::MatrixXd& J, const Eigen::VectorXd& r0, std::vector<bool> block_is_pose,
                    std::vector<std::vector<double>> x0);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::MatrixXd J_;
  Eigen::VectorXd r0_;
  std::vector<bool> is_pose_;
  std::vector<std::vector<double>> x0_;
  std::vector<int> tangent_offset_;
};

}  // namespace mrio
