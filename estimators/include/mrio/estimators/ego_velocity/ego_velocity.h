#pragma once
// Radar ego-velocity: sensing-radius filtering of each radar's points, then one joint solve
// over all radars of a time slot for the body velocity v_b, with each radar's lever arm:
//   v_d = -d_r . R_br^T (v_b + omega_b x p_br)   (static target, d_r unit direction in r)
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/stats.h"
#include "mrio/core/types.h"

namespace mrio {

enum class EgoVelocityMethod {
  kLeastSquares,       ///< the paper: (H^T H)^-1 H^T y after sensing-radius filtering
  kTotalLeastSquares,  ///< errors-in-variables solve: unbiased when directions are noisy
  kRansac,             ///< RANSAC inlier set, then least squares (the EKF-RIO front end)
  /// Least squares with the normal equations corrected for azimuth/elevation noise of unit
  /// directions (the regressors' second moments on the sphere). Measured on 2/5 deg noise: LS is
  /// biased +0.29 % of speed, TLS +0.38 %, this one within 0.05 %.
  kErrorsInVariables,
};
EgoVelocityMethod egoVelocityMethodFromString(const std::string& name);  ///< throws on unknown
std::string toString(EgoVelocityMethod method);

struct EgoVelocityOptions {
  EgoVelocityMethod method = EgoVelocityMethod::kLeastSquares;
  int min_points = 5;           ///< fewer inliers: no solution
  double max_condition = 50.0;  ///< sqrt of eigenvalue ratio of H^T H; above: degenerate
  double doppler_sigma = 0.05;  ///< [m/s] floor of the per-point noise (quantisation ~0.125/sqrt(12))
  /// [m/s] added in quadrature to each axis of the solution covariance: per-scan errors the
  /// residuals cannot show (quantisation shared by all points, scan-internal motion, timing).
  double velocity_sigma_offset = 0.04;
  double direction_sigma = 0.06;   ///< [rad] angle noise of the directions (TLS weighting)
  double azimuth_sigma = 0.035;    ///< [rad] (~2 deg) errors-in-variables correction, radar x boresight
  double elevation_sigma = 0.087;  ///< [rad] (~5 deg)
  double outlier_sigmas = 3.0;     ///< reject |residual| > k * robust sigma, then re-solve
  double outlier_min_abs = 0.15;   ///< [m/s] never reject residuals below this
  int outlier_iterations = 3;
  // Zero velocity: static clutter removal leaves static scans nearly empty or all zero.
  double zero_doppler_abs = 0.05;  ///< [m/s] a point counts as zero Doppler below this
  double zero_fraction = 0.9;      ///< this share of zero-Doppler points means standstill
  int zero_min_points = 2;
  // Doppler quantisation (TI: Doppler FFT bins of ~0.12 m/s). Rounding to bins that are wide against
  // the noise biases a least-squares solve by up to ~1 % of speed, depending on where the true Doppler
  // falls within its bin. The solve then treats each value as an interval (bin +- step/2) of a
  // Gaussian and takes its maximum likelihood by EM: a few re-solves on the conditional means.
  double doppler_quantization = -1.0;  ///< [m/s] bin width; < 0 detect per scan, 0 off
  double doppler_bin_sigma = 0.03;     ///< [m/s] Doppler noise before rounding (plus angle noise x speed)
  int quantization_iterations = 4;     ///< EM steps (0 off)
  /// Whether the radar's static clutter removal empties the zero-Doppler bin (see
  /// zeroBinSelectionShift): auto assumes so for a quantised radar until one of its scans holds a
  /// zero-Doppler point (a radar without the removal reports them whenever it stands still).
  /// Default auto: on two independently written simulators the correction shortens mrio-ekf's path
  /// by 0.2-0.4 % and leaves it closer to the true length on both (mean |error|: mrio sim, 20 runs,
  /// 0.37 -> 0.15 %; the other simulator, 6 runs, 0.58 -> 0.36 %). In 2D error it wins on the other
  /// simulator (Pixhawk loops 0.125 -> 0.097 m) and loses on MRIO's own (0.144 -> 0.162 m), whose
  /// seeds 1-2 carry an opposite speed bias of their own; see the session-8 note. A radar without
  /// the removal (zero-Doppler points seen, as on the shared TI recording) is left alone.
  std::string zero_bin = "auto";  ///< auto | removed | kept
  /// Residual test: a solve whose residual chi-square (per-point noise from Doppler, bin and angle
  /// noise at that speed, scaled by its running median over slots) exceeds 4x this quantile (a normal
  /// z-score, 3.09 = p 0.001) is no measurement (e.g. a turn on the spot that leaves mostly people
  /// and ghosts after clutter removal); <= 0 disables.
  double residual_test_z = 3.09;
  // RANSAC (3-point samples as in the EKF-RIO front end)
  double ransac_inlier_threshold = 0.15;
  double ransac_outlier_probability = 0.4;
  double ransac_success_probability = 0.9999;
  std::uint32_t ransac_seed = 42;

  /// Empty string when valid, else what is wrong (Ceres Solver::Options::IsValid style).
  std::string validate() const;
};

/// Why a point was rejected (counted per reason in the run summary).
enum class RejectReason {
  kNonFinite,
  kInnerRadius,
  kOuterRadius,
  kZBand,
  kIntensity,
  kDopplerRange,
  kOutlier
};
const char* toString(RejectReason reason);

/// Applies one radar's RadarFilter. Keeps points that pass; counts the others in `stats`
/// under "reject/<reason>". Without `has_intensity` (the source had no intensity field) the
/// intensity threshold does not apply.
std::vector<RadarPoint> filterPoints(const RadarExtrinsic& radar, const std::vector<RadarPoint>& points,
                                     RunStats* stats, bool has_intensity = true);

struct EgoVelocityResult {
  enum class Status { kOk, kStatic, kTooFewPoints, kDegenerate };
  Status status = Status::kTooFewPoints;
  Eigen::Vector3d v_b = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Identity();
  int n_points = 0;   ///< after the sensing-radius filter
  int n_inliers = 0;  ///< used in the final solve
  double residual_rms = 0.0;
  double condition = 0.0;
  std::vector<Eigen::Vector3f> inliers_b;  ///< inlier positions in the body frame (for the map)
  bool ok() const { return status == Status::kOk || status == Status::kStatic; }
  /// Every axis' sigma below max_sigma: certain enough to say "moving" (ghosts and people around a
  /// robot at rest give solves with sigmas of tenths of a metre per second).
  bool sigmasBelow(double max_sigma) const { return cov.diagonal().maxCoeff() < max_sigma * max_sigma; }
};
const char* toString(EgoVelocityResult::Status status);

/// One scan of a slot with what the solve needs to refer it to the slot's reference time.
struct SlotScan {
  const RadarScan* scan = nullptr;
  Eigen::Vector3d omega_b = Eigen::Vector3d::Zero();  ///< body rate at the scan's time (lever arm)
  /// v_b(scan time) - v_b(reference time), predicted by the filter; zero for a single time.
  Eigen::Vector3d velocity_offset_b = Eigen::Vector3d::Zero();
};

class EgoVelocitySolver {
 public:
  EgoVelocitySolver(const EgoVelocityOptions& options, const Rig& rig);  ///< throws if invalid

  /// Joint solve over the scans of one slot (any subset of the rig's radars). `omega_b` is the
  /// body angular rate (bias-corrected gyro) for the lever-arm term.
  EgoVelocityResult solve(const std::vector<const RadarScan*>& slot, const Eigen::Vector3d& omega_b,
                          RunStats* stats);
  /// Joint solve over scans taken at different times: the result is v_b at the reference time
  /// the offsets refer to.
  EgoVelocityResult solve(const std::vector<SlotScan>& slot, RunStats* stats);

  const EgoVelocityOptions& options() const { return options_; }

 private:
  struct Row {
    Eigen::Vector3d h;  ///< -d_b, the regressor
    double y;           ///< v_d + d_b . (omega x p_br)
    Eigen::Vector3f p_b;
    Eigen::Vector3d t_az, t_el;  ///< body-frame unit tangents of azimuth and elevation at d
    double bin = 0.0;            ///< [m/s] Doppler quantisation of its scan (0: not quantised)
    /// y of a zero raw Doppler, d_b . (omega x p_br + offset), when the zero bin is removed (else NaN)
    double y_zero = std::numeric_limits<double>::quiet_NaN();
  };
  /// Doppler bin of this scan's points (0: not quantised); detected bins are remembered per radar.
  double quantizationOf(int radar_id, const std::vector<RadarPoint>& points);
  /// EM towards the maximum likelihood of the binned Doppler values; refines v in place.
  /// Chi-square of the residuals against the expected per-point noise at velocity v.
  double residualChi2(const std::vector<Row>& rows, const std::vector<int>& idx,
                      const Eigen::Vector3d& v) const;
  bool refineQuantized(const std::vector<Row>& rows, const std::vector<int>& idx, Eigen::Vector3d* v,
                       double* condition) const;
  EgoVelocityResult solveRows(const std::vector<Row>& rows, RunStats* stats);
  /// Solves on rows[idx] with the configured estimator; false if degenerate.
  bool fit(const std::vector<Row>& rows, const std::vector<int>& idx, EgoVelocityMethod method,
           Eigen::Vector3d* v, double* condition) const;
  std::vector<int> ransacInliers(const std::vector<Row>& rows);

  EgoVelocityOptions options_;
  Rig rig_;
  std::mt19937 rng_;
  std::vector<double> detected_bin_;       ///< per radar, 0 until detected
  std::vector<char> zero_bin_seen_;        ///< per radar: a zero-Doppler point was reported
  double log_typical_chi2_per_dof_ = 0.0;  ///< running median (log) of the residual chi2 per dof
  int residual_tests_ = 0;
};

}  // namespace mrio
