#include "mrio/estimators/ekf_rio/ekf_rio_model.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/estimators/common/barometer.h"

namespace mrio {

Eigen::Vector3d predictRadarVelocity(const RioCloneState& x, const Pose3& T_br, const RioRadarInputs& in,
                                     double dtd) {
  const Eigen::Vector3d omega = in.gyro_mean_b - x.b_g;
  const Eigen::Matrix3d R_wb = x.q_wb.toRotationMatrix();
  // The state at the true measurement instant, extrapolated from the clone by dtd.
  const Eigen::Matrix3d R_true = dtd == 0.0 ? R_wb : Eigen::Matrix3d(R_wb * expSO3(omega * dtd));
  const Eigen::Vector3d v_true = x.v_w + dtd * (R_wb * in.accel_b + in.gravity_w);
  Eigen::Vector3d u = R_true.transpose() * v_true;
  if (in.use_omega) u += omega.cross(T_br.p);
  return T_br.R().transpose() * u;
}

RioRadarJacobian radarVelocityJacobian(const RioCloneState& x, const Pose3& T_br, const RioRadarInputs& in) {
  RioRadarJacobian J;
  const Eigen::Vector3d omega = in.gyro_mean_b - x.b_g;
  const Eigen::Matrix3d R_wb = x.q_wb.toRotationMatrix();
  const Eigen::Matrix3d R_rb = T_br.R().transpose();
  const Eigen::Vector3d v_b = R_wb.transpose() * x.v_w;
  Eigen::Vector3d u = v_b;
  if (in.use_omega) u += omega.cross(T_br.p);
  J.d_v = R_rb * R_wb.transpose();
  J.d_theta = R_rb * skew(v_b);  // (R Exp(dtheta))^T v = v_b + [v_b]x dtheta
  if (in.use_omega) {
    J.d_bg = R_rb * skew(T_br.p);  // d(omega x l)/d b_g = [l]x, omega = gyro - b_g
    J.d_l = R_rb * skew(omega);
  }
  J.d_phi = skew(R_rb * u);  // (R_br Exp(dphi))^T u = v_r + [v_r]x dphi
  // d/dtd: the attitude turns by omega dtd, the velocity grows by the kinematic acceleration.
  J.d_td = R_rb * (skew(v_b) * omega + in.accel_b + R_wb.transpose() * in.gravity_w);
  return J;
}

// ---- barometer -------------------------------------------------------------------------------

double baroNegativeHeight(double pressure_pa) {
  // The published sea-level pressure (the constants are the standard atmosphere's; barometer.h).
  return -pressureHeight(pressure_pa, 101320.0);
}

double predictBaroNegativeHeight(const Eigen::Vector3d& p_w, double b_alt) { return b_alt - p_w.z(); }

RioBaroJacobian baroJacobian(const Eigen::Vector3d& p_w, double b_alt) {
  (void)p_w;
  (void)b_alt;
  RioBaroJacobian J;
  J.d_p = Eigen::RowVector3d(0.0, 0.0, -1.0);
  J.d_b_alt = 1.0;
  return J;
}

// ---- radar front end --------------------------------------------------------------------------

std::string EkfRioRadarOptions::validate() const {
  if (!(min_dist >= 0.0 && max_dist > min_dist)) return "radar: need 0 <= min_dist < max_dist";
  if (!(azimuth_thresh_deg > 0.0 && elevation_thresh_deg > 0.0)) return "radar: angle thresholds must be > 0";
  if (!(filter_min_z < filter_max_z)) return "radar: need filter_min_z < filter_max_z";
  if (!(doppler_correction_factor > 0.0)) return "radar.doppler_correction_factor must be > 0";
  if (!(thresh_zero_velocity >= 0.0)) return "radar.thresh_zero_velocity must be >= 0";
  if (!(allowed_outlier_percentage >= 0.0 && allowed_outlier_percentage < 1.0))
    return "radar.allowed_outlier_percentage must be in [0, 1)";
  if (!(sigma_zero_velocity.minCoeff() > 0.0)) return "radar.sigma_zero_velocity must be > 0";
  if (!(sigma_offset.minCoeff() >= 0.0)) return "radar.sigma_offset must be >= 0";
  if (!(max_sigma.minCoeff() > 0.0)) return "radar.max_sigma must be > 0";
  if (!(max_r_cond > 1.0)) return "radar.max_r_cond must be > 1";
  if (!(outlier_prob > 0.0 && outlier_prob < 1.0)) return "radar.outlier_prob must be in (0, 1)";
  if (!(success_prob > 0.0 && success_prob < 1.0)) return "radar.success_prob must be in (0, 1)";
  if (!(inlier_thresh > 0.0)) return "radar.inlier_thresh must be > 0";
  return "";
}

void visitOptions(OptionsVisitor& v, EkfRioRadarOptions& o) {
  v.field("min_dist", o.min_dist);
  v.field("max_dist", o.max_dist);
  v.field("min_db", o.min_db);
  v.field("azimuth_thresh_deg", o.azimuth_thresh_deg);
  v.field("elevation_thresh_deg", o.elevation_thresh_deg);
  v.field("filter_min_z", o.filter_min_z);
  v.field("filter_max_z", o.filter_max_z);
  v.field("filter_z_level", o.filter_z_level);
  v.field("doppler_correction_factor", o.doppler_correction_factor);
  v.field("thresh_zero_velocity", o.thresh_zero_velocity);
  v.field("allowed_outlier_percentage", o.allowed_outlier_percentage);
  v.field("sigma_zero_velocity", o.sigma_zero_velocity);
  v.field("sigma_offset", o.sigma_offset);
  v.field("max_sigma", o.max_sigma);
  v.field("use_diagonal_noise", o.use_diagonal_noise);
  v.field("max_r_cond", o.max_r_cond);
  v.field("use_ransac", o.use_ransac);
  v.field("outlier_prob", o.outlier_prob);
  v.field("success_prob", o.success_prob);
  v.field("inlier_thresh", o.inlier_thresh);
  v.field("ransac_seed", o.ransac_seed);
}

const char* toString(RioRadarVelocity::Status s) {
  switch (s) {
    case RioRadarVelocity::Status::kOk:
      return "ok";
    case RioRadarVelocity::Status::kZeroVelocity:
      return "zero_velocity";
    case RioRadarVelocity::Status::kTooFewPoints:
      return "too_few_points";
    case RioRadarVelocity::Status::kFailed:
      return "failed";
  }
  return "?";
}

namespace {

// The repository's solver configured as the published estimator: RANSAC (3-point samples) or
// plain least squares on the gated points of one radar, in its own frame (identity extrinsic, no
// lever arm), without the MRIO outlier loop, noise floors or zero-velocity shortcut.
EgoVelocityOptions solverOptions(const EkfRioRadarOptions& o) {
  const std::string e = o.validate();
  if (!e.empty()) throw std::invalid_argument("ekf-rio options: " + e);
  EgoVelocityOptions s;
  s.method = o.use_ransac ? EgoVelocityMethod::kRansac : EgoVelocityMethod::kLeastSquares;
  s.min_points = 4;  // the published sigma estimate divides by n - 3: three inliers fail
  s.max_condition = std::sqrt(o.max_r_cond);  // our condition is sqrt(lmax / lmin)
  s.doppler_sigma = 1e-12;
  s.velocity_sigma_offset = 0.0;
  s.outlier_iterations = 0;
  s.zero_doppler_abs = 1e-12;  // the published zero-velocity test runs before the solver
  s.zero_fraction = 1.0;
  s.ransac_inlier_threshold = o.inlier_thresh;
  s.ransac_outlier_probability = o.outlier_prob;
  s.ransac_success_probability = o.success_prob;
  s.ransac_seed = static_cast<std::uint32_t>(o.ransac_seed);
  // The published estimator takes the Doppler values as they are and has no residual test.
  s.doppler_quantization = 0.0;
  s.quantization_iterations = 0;
  s.residual_test_z = 0.0;
  return s;
}

Rig radarFrameRig() {
  Rig rig;
  RadarExtrinsic r;
  r.name = "radar";
  r.filter.inner_radius = 0.0;
  r.filter.outer_radius = 1e12;
  r.filter.max_abs_doppler = 1e12;
  rig.radars.push_back(r);
  return rig;
}

}  // namespace

RioRadarFrontend::RioRadarFrontend(const EkfRioRadarOptions& options, bool with_intensities)
    : options_(options),
      with_intensities_(with_intensities),
      solver_(solverOptions(options), radarFrameRig()) {}

RioRadarVelocity RioRadarFrontend::estimate(const RadarScan& scan, RunStats* stats,
                                            const Eigen::Matrix3d& R_level_r) {
  RioRadarVelocity out;
  gated_.t = scan.t;
  gated_.radar_id = 0;
  gated_.points.clear();
  const double az_max = options_.azimuth_thresh_deg * kRadPerDeg;
  const double el_max = options_.elevation_thresh_deg * kRadPerDeg;
  // Without an intensity field there is nothing to gate on (the decoder fills in 0, which would
  // fail min_db for every point and leave the filter on the IMU alone).
  const bool gate_intensity = scan.has_intensity;
  if (!gate_intensity && stats && !scan.points.empty()) stats->count("ekf_rio/scans_without_intensity");
  const bool level = options_.filter_z_level;
  for (const RadarPoint& p : scan.points) {
    if (!p.p_r.allFinite() || !std::isfinite(p.doppler)) continue;
    const double r = p.p_r.norm();
    const double az = std::atan2(p.p_r.y(), p.p_r.x());
    const double el = std::atan2(p.p_r.z(), std::hypot(p.p_r.x(), p.p_r.y()));
    const double z = level ? R_level_r.row(2).dot(p.p_r) : p.p_r.z();
    if (r > options_.min_dist && r < options_.max_dist &&
        (!gate_intensity || p.intensity > options_.min_db) && std::abs(az) < az_max &&
        std::abs(el) < el_max && z > options_.filter_min_z && z < options_.filter_max_z) {
      RadarPoint q = p;
      q.doppler *= options_.doppler_correction_factor;
      gated_.points.push_back(q);
    }
  }
  const int n = static_cast<int>(gated_.points.size());
  out.n_valid = n;
  if (stats) stats->count("reject/ekf_rio_gates", static_cast<std::int64_t>(scan.points.size()) - n);
  if (n <= 2) return out;  // the published estimator needs more than two valid targets

  // Zero velocity: the (1 - allowed_outlier_percentage) quantile of |Doppler| below the threshold.
  std::vector<double> abs_doppler;
  abs_doppler.reserve(gated_.points.size());
  for (const RadarPoint& p : gated_.points) abs_doppler.push_back(std::abs(p.doppler));
  const std::size_t k =
      std::min(static_cast<std::size_t>(static_cast<double>(n) * (1.0 - options_.allowed_outlier_percentage)),
               abs_doppler.size() - 1);
  std::nth_element(abs_doppler.begin(), abs_doppler.begin() + static_cast<long>(k), abs_doppler.end());
  if (abs_doppler[k] < options_.thresh_zero_velocity) {
    out.status = RioRadarVelocity::Status::kZeroVelocity;
    out.v_r.setZero();
    out.sigma = options_.sigma_zero_velocity;
    out.cov = out.sigma.cwiseAbs2().asDiagonal();
    for (const RadarPoint& p : gated_.points)
      if (std::abs(p.doppler) < options_.thresh_zero_velocity) {
        out.inliers_r.push_back(p.p_r.cast<float>());
        if (with_intensities_) out.inliers_intensity.push_back(static_cast<float>(p.intensity));
      }
    return out;
  }

  EgoVelocityResult res = solver_.solve({&gated_}, Eigen::Vector3d::Zero(), nullptr);
  if (!res.ok()) {
    out.status = res.status == EgoVelocityResult::Status::kTooFewPoints
                     ? RioRadarVelocity::Status::kTooFewPoints
                     : RioRadarVelocity::Status::kFailed;
    return out;
  }
  // Per-axis sigma of the least-squares solution against the plausibility limits, then the
  // published offsets added to the variances (reve solve3DLsq).
  const Eigen::Vector3d var = res.cov.diagonal();
  if (!var.allFinite() || (var.array() < 0.0).any() ||
      (var.cwiseSqrt().array() >= options_.max_sigma.array()).any()) {
    out.status = RioRadarVelocity::Status::kFailed;
    if (stats) stats->count("ekf_rio/radar_sigma_too_large");
    return out;
  }
  const Eigen::Vector3d sigma = (var + options_.sigma_offset.cwiseAbs2()).cwiseSqrt();
  out.status = RioRadarVelocity::Status::kOk;
  out.v_r = res.v_b;  // the solver's "body" is this radar's own frame
  out.sigma = sigma;
  if (options_.use_diagonal_noise) {
    out.cov = sigma.cwiseAbs2().asDiagonal();
  } else {
    out.cov = 0.5 * (res.cov + res.cov.transpose());
    out.cov.diagonal() += options_.sigma_offset.cwiseAbs2();
  }
  out.inliers_r = std::move(res.inliers_b);
  if (!with_intensities_) return out;
  // The solver returns inlier positions (its "body" is the radar frame): their intensities by match.
  out.inliers_intensity.reserve(out.inliers_r.size());
  for (const Eigen::Vector3f& q : out.inliers_r) {
    float intensity = 0.0f;
    for (const RadarPoint& p : gated_.points)
      if ((p.p_r.cast<float>() - q).squaredNorm() < 1e-12f) {
        intensity = static_cast<float>(p.intensity);
        break;
      }
    out.inliers_intensity.push_back(intensity);
  }
  return out;
}

}  // namespace mrio
