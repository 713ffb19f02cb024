#pragma once
// The EKF-RIO radar and barometer measurements and the radar front end, free of filter
// bookkeeping so that tests can check them on their own.
//
// Measurement (Doer & Trommer 2020, eq. of the radar ego velocity; Kim et al. 2025 for the time
// offset): the radar's own velocity in its frame, seen at the clone of the navigation state taken
// at the radar scan time,
//   v_r = R_br^T (R_wb^T v_w + omega x l_br),     omega = mean gyro over the radar frame - b_g.
// A time-offset error dtd moves the true measurement instant to t_clone + dtd; to first order the
// attitude turns by omega * dtd and the velocity changes by the kinematic acceleration
// R_wb f + g_w (f the bias-corrected specific force). Error states follow conventions.h: right
// perturbations R_wb Exp(dtheta) and R_br Exp(dphi), additive elsewhere.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "mrio/core/options_visitor.h"
#include "mrio/core/rig.h"
#include "mrio/core/stats.h"
#include "mrio/core/types.h"
#include "mrio/estimators/ego_velocity/ego_velocity.h"

namespace mrio {

/// The part of the navigation state a radar measurement sees (the stochastic clone).
struct RioCloneState {
  Eigen::Quaterniond q_wb = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_w = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_g = Eigen::Vector3d::Zero();
};

/// IMU quantities the measurement uses besides the state.
struct RioRadarInputs {
  Eigen::Vector3d gyro_mean_b = Eigen::Vector3d::Zero();  ///< raw gyro averaged over the radar frame
  Eigen::Vector3d accel_b = Eigen::Vector3d::Zero();      ///< bias-corrected specific force at the clone
  Eigen::Vector3d gravity_w = Eigen::Vector3d(0.0, 0.0, -9.81);
  bool use_omega = true;  ///< lever-arm term omega x l_br (ekf_rio `use_w`)
};

/// Predicted radar velocity (radar frame) when the true measurement time is t_clone + dtd.
Eigen::Vector3d predictRadarVelocity(const RioCloneState& x, const Pose3& T_br, const RioRadarInputs& in,
                                     double dtd = 0.0);

/// Jacobians of predictRadarVelocity at dtd = 0 with respect to the error states.
struct RioRadarJacobian {
  Eigen::Matrix3d d_p = Eigen::Matrix3d::Zero();      ///< clone position (always zero)
  Eigen::Matrix3d d_v = Eigen::Matrix3d::Zero();      ///< clone world velocity
  Eigen::Matrix3d d_theta = Eigen::Matrix3d::Zero();  ///< clone attitude (right perturbation)
  Eigen::Matrix3d d_bg = Eigen::Matrix3d::Zero();     ///< clone gyro bias
  Eigen::Matrix3d d_l = Eigen::Matrix3d::Zero();      ///< extrinsic translation l_br
  Eigen::Matrix3d d_phi = Eigen::Matrix3d::Zero();    ///< extrinsic rotation (right perturbation of R_br)
  Eigen::Vector3d d_td = Eigen::Vector3d::Zero();     ///< IMU-radar time offset
};
RioRadarJacobian radarVelocityJacobian(const RioCloneState& x, const Pose3& T_br, const RioRadarInputs& in);

/// Barometric altimeter (ekf_rio BaroAltimeter): air pressure [Pa] to the *negative* height [m]
/// above the standard-atmosphere level P_0 = 101320 Pa, h_neg = R T_0 / (g_0 M) ln(p / P_0)
/// (positive down, as the published filter's NED z). Not finite for p <= 0.
double baroNegativeHeight(double pressure_pa);

/// Predicted barometer measurement: the negative height h_neg = b_alt - p_w.z. The world z is up
/// (conventions.h); the published NED filter writes the same model as p_z + b_alt, its b_alt
/// being the barometer's negative height at the odometry origin.
double predictBaroNegativeHeight(const Eigen::Vector3d& p_w, double b_alt);

/// Jacobians of predictBaroNegativeHeight with respect to the error states (additive).
struct RioBaroJacobian {
  Eigen::RowVector3d d_p = Eigen::RowVector3d::Zero();  ///< position
  double d_b_alt = 0.0;                                 ///< barometer offset
};
RioBaroJacobian baroJacobian(const Eigen::Vector3d& p_w, double b_alt);

/// The radar ego-velocity front end of EKF-RIO (reve radar_ego_velocity_estimator, the version
/// rio's ekf_rio uses since commit 9d57b3c): point gates, the zero-velocity test, then RANSAC +
/// least squares, per radar scan, in the radar frame. Not reproduced: its ODR refinement
/// (use_odr), which only runs above min_speed_odr = 4 m/s with more than 10 inliers.
/// Published axes are the TI sensor's native x right / y boresight / z up; here the radar frame
/// is MRIO's x boresight / y left / z up (conventions.h), so per-axis values are remapped
/// (native x -> our y, native y -> our x) and angles are measured from our x boresight.
struct EkfRioRadarOptions {
  double min_dist = 0.25;              ///< [m] ekf_rio_default.yaml min_dist
  double max_dist = 100.0;             ///< [m] max_dist
  double min_db = 3.0;                 ///< [dB] min_db (points need intensity > min_db)
  double azimuth_thresh_deg = 60.0;    ///< azimuth_thresh_deg (off boresight)
  double elevation_thresh_deg = 60.0;  ///< elevation_thresh_deg
  double filter_min_z = -3.0;          ///< [m] filter_min_z: a point's z must exceed it
  double filter_max_z = 3.0;           ///< [m] filter_max_z: and be below this
  /// Where that z is measured: false, the radar frame (ekf_rio); true, the point rotated by the
  /// clone's attitude and the extrinsic into world axes at the radar, so the band is a height band
  /// around the radar (x_rio passes C_stab_r = C_n_b C_b_r to reve's estimate()).
  bool filter_z_level = false;
  double doppler_correction_factor = 1.0;  ///< radar_velocity_correction_factor
  double thresh_zero_velocity = 0.05;      ///< [m/s] thresh_zero_velocity
  double allowed_outlier_percentage = 0.25;
  Eigen::Vector3d sigma_zero_velocity = Eigen::Vector3d::Constant(0.025);  ///< [m/s] sigma_zero_velocity_*
  /// [m/s] sigma_offset_radar_{y,x,z}: its square is added to each axis' variance
  Eigen::Vector3d sigma_offset = Eigen::Vector3d(0.025, 0.05, 0.05);
  /// [m/s] max_sigma_{y,x,z}: a least-squares sigma (before the offset) not below it: rejected
  Eigen::Vector3d max_sigma = Eigen::Vector3d(0.2, 0.2, 0.2);
  /// Only the per-axis variances of the least-squares solution as R (ekf_rio, through reve's
  /// sigma overload); false: its full covariance plus the offsets (x_rio use_diagonal_noise: False).
  bool use_diagonal_noise = true;
  double max_r_cond = 1.0e3;  ///< max_r_cond: eigenvalue ratio of H^T H (the estimator hard-codes 1e3)
  bool use_ransac = true;
  double outlier_prob = 0.4;
  double success_prob = 0.9999;
  double inlier_thresh = 0.15;  ///< [m/s]
  int ransac_seed = 42;         ///< the published code seeds from std::random_device; fixed here
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, EkfRioRadarOptions& o);

struct RioRadarVelocity {
  enum class Status { kOk, kZeroVelocity, kTooFewPoints, kFailed };
  Status status = Status::kTooFewPoints;
  Eigen::Vector3d v_r = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma = Eigen::Vector3d::Zero();  ///< per-axis standard deviation used as R
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();    ///< R, radar frame (diag(sigma^2) unless full)
  std::vector<Eigen::Vector3f> inliers_r;           ///< inlier positions, radar frame
  std::vector<float> inliers_intensity;             ///< their intensities (SNR), if asked for
  int n_valid = 0;                                  ///< points through the gates
  bool ok() const { return status == Status::kOk || status == Status::kZeroVelocity; }
};
const char* toString(RioRadarVelocity::Status s);

class RioRadarFrontend {
 public:
  /// with_intensities: also fill RioRadarVelocity::inliers_intensity. Throws if invalid.
  explicit RioRadarFrontend(const EkfRioRadarOptions& options, bool with_intensities = false);
  /// R_level_r: world axes from the radar's, the clone's R_wb R_br (used by filter_z_level).
  RioRadarVelocity estimate(const RadarScan& scan, RunStats* stats,
                            const Eigen::Matrix3d& R_level_r = Eigen::Matrix3d::Identity());

 private:
  EkfRioRadarOptions options_;
  bool with_intensities_;
  EgoVelocitySolver solver_;
  RadarScan gated_;
};

}  // namespace mrio
