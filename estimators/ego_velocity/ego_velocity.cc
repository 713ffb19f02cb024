#include "mrio/estimators/ego_velocity/ego_velocity.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "mrio/estimators/common/doppler_bins.h"

namespace mrio {

EgoVelocityMethod egoVelocityMethodFromString(const std::string& name) {
  if (name == "least_squares") return EgoVelocityMethod::kLeastSquares;
  if (name == "total_least_squares") return EgoVelocityMethod::kTotalLeastSquares;
  if (name == "ransac") return EgoVelocityMethod::kRansac;
  if (name == "errors_in_variables") return EgoVelocityMethod::kErrorsInVariables;
  throw std::invalid_argument("unknown ego-velocity method '" + name +
                              "' (least_squares, total_least_squares, ransac, errors_in_variables)");
}

std::string toString(EgoVelocityMethod method) {
  switch (method) {
    case EgoVelocityMethod::kLeastSquares:
      return "least_squares";
    case EgoVelocityMethod::kTotalLeastSquares:
      return "total_least_squares";
    case EgoVelocityMethod::kRansac:
      return "ransac";
    case EgoVelocityMethod::kErrorsInVariables:
      return "errors_in_variables";
  }
  return "?";
}

const char* toString(RejectReason reason) {
  switch (reason) {
    case RejectReason::kNonFinite:
      return "non_finite";
    case RejectReason::kInnerRadius:
      return "inner_radius";
    case RejectReason::kOuterRadius:
      return "outer_radius";
    case RejectReason::kZBand:
      return "z_band";
    case RejectReason::kIntensity:
      return "intensity";
    case RejectReason::kDopplerRange:
      return "doppler_range";
    case RejectReason::kOutlier:
      return "doppler_outlier";
  }
  return "?";
}

const char* toString(EgoVelocityResult::Status status) {
  switch (status) {
    case EgoVelocityResult::Status::kOk:
      return "ok";
    case EgoVelocityResult::Status::kStatic:
      return "static";
    case EgoVelocityResult::Status::kTooFewPoints:
      return "too_few_points";
    case EgoVelocityResult::Status::kDegenerate:
      return "degenerate";
  }
  return "?";
}

std::string EgoVelocityOptions::validate() const {
  if (min_points < 3) return "ego_velocity.min_points must be >= 3 (three unknowns)";
  if (!(max_condition > 1.0)) return "ego_velocity.max_condition must be > 1";
  if (!(doppler_sigma > 0.0)) return "ego_velocity.doppler_sigma must be > 0";
  if (!(direction_sigma > 0.0)) return "ego_velocity.direction_sigma must be > 0";
  if (!(azimuth_sigma >= 0.0 && elevation_sigma >= 0.0 && azimuth_sigma < 0.5 && elevation_sigma < 0.5))
    return "ego_velocity.azimuth_sigma and elevation_sigma must be in [0, 0.5) rad";
  if (!(doppler_bin_sigma > 0.0)) return "ego_velocity.doppler_bin_sigma must be > 0";
  if (!std::isfinite(doppler_quantization)) return "ego_velocity.doppler_quantization must be finite";
  if (quantization_iterations < 0) return "ego_velocity.quantization_iterations must be >= 0";
  if (zero_bin != "auto" && zero_bin != "removed" && zero_bin != "kept")
    return "ego_velocity.zero_bin must be auto, removed or kept";
  if (velocity_sigma_offset < 0.0) return "ego_velocity.velocity_sigma_offset must be >= 0";
  if (!(outlier_sigmas > 0.0)) return "ego_velocity.outlier_sigmas must be > 0";
  if (outlier_min_abs < 0.0) return "ego_velocity.outlier_min_abs must be >= 0";
  if (outlier_iterations < 0) return "ego_velocity.outlier_iterations must be >= 0";
  if (!(zero_fraction > 0.0 && zero_fraction <= 1.0)) return "ego_velocity.zero_fraction must be in (0, 1]";
  if (zero_min_points < 1) return "ego_velocity.zero_min_points must be >= 1";
  if (!(ransac_inlier_threshold > 0.0)) return "ego_velocity.ransac_inlier_threshold must be > 0";
  if (!(ransac_outlier_probability > 0.0 && ransac_outlier_probability < 1.0))
    return "ego_velocity.ransac_outlier_probability must be in (0, 1)";
  if (!(ransac_success_probability > 0.0 && ransac_success_probability < 1.0))
    return "ego_velocity.ransac_success_probability must be in (0, 1)";
  return "";
}

std::vector<RadarPoint> filterPoints(const RadarExtrinsic& radar, const std::vector<RadarPoint>& points,
                                     RunStats* stats, bool has_intensity) {
  std::vector<RadarPoint> kept;
  kept.reserve(points.size());
  const RadarFilter& f = radar.filter;
  auto reject = [&](RejectReason r) {
    if (stats) stats->count(std::string("reject/") + toString(r));
  };
  for (const RadarPoint& p : points) {
    if (!p.p_r.allFinite() || !std::isfinite(p.doppler)) {
      reject(RejectReason::kNonFinite);
      continue;
    }
    const double range = p.p_r.norm();
    if (range < f.inner_radius) {
      reject(RejectReason::kInnerRadius);
      continue;
    }
    if (range > f.outer_radius) {
      reject(RejectReason::kOuterRadius);
      continue;
    }
    if (std::abs(p.doppler) > f.max_abs_doppler) {
      reject(RejectReason::kDopplerRange);
      continue;
    }
    if (has_intensity && p.intensity < f.min_intensity) {
      reject(RejectReason::kIntensity);
      continue;
    }
    const double z_b = (radar.T_br * p.p_r).z();
    if (z_b < f.z_min || z_b > f.z_max) {
      reject(RejectReason::kZBand);
      continue;
    }
    kept.push_back(p);
  }
  return kept;
}

EgoVelocitySolver::EgoVelocitySolver(const EgoVelocityOptions& options, const Rig& rig)
    : options_(options),
      rig_(rig),
      rng_(options.ransac_seed),
      detected_bin_(rig.radars.size(), 0.0),
      zero_bin_seen_(rig.radars.size(), 0) {
  const std::string err = options_.validate();
  if (!err.empty()) throw std::invalid_argument(err);
}

EgoVelocityResult EgoVelocitySolver::solve(const std::vector<const RadarScan*>& slot,
                                           const Eigen::Vector3d& omega_b, RunStats* stats) {
  std::vector<SlotScan> scans;
  scans.reserve(slot.size());
  for (const RadarScan* s : slot) scans.push_back({s, omega_b, Eigen::Vector3d::Zero()});
  return solve(scans, stats);
}

EgoVelocityResult EgoVelocitySolver::solve(const std::vector<SlotScan>& slot, RunStats* stats) {
  std::vector<Row> rows;
  for (const SlotScan& entry : slot) {
    const RadarScan* scan = entry.scan;
    if (scan->radar_id < 0 || scan->radar_id >= static_cast<int>(rig_.radars.size()))
      throw std::out_of_range("radar scan with radar_id " + std::to_string(scan->radar_id) +
                              " outside the rig's " + std::to_string(rig_.radars.size()) + " radars");
    const RadarExtrinsic& radar = rig_.radars[static_cast<std::size_t>(scan->radar_id)];
    const Eigen::Matrix3d R_br = radar.T_br.R();
    // Doppler of a static target: v_d = -d_b . (v_b(t_scan) + omega x p_br), with
    // v_b(t_scan) = v_b(t_ref) + offset; everything but v_b(t_ref) moves to the measurement side.
    const Eigen::Vector3d known_velocity_b = entry.omega_b.cross(radar.T_br.p) + entry.velocity_offset_b;
    const std::vector<RadarPoint> points = filterPoints(radar, scan->points, stats, scan->has_intensity);
    const double bin = quantizationOf(scan->radar_id, points);
    if (stats && bin > 0.0) stats->count("ego_velocity/quantized_scans");
    const bool zero_removed = zeroBinRemoved(options_.zero_bin, bin, points,
                                             &zero_bin_seen_[static_cast<std::size_t>(scan->radar_id)]);
    for (const RadarPoint& p : points) {
      const Eigen::Vector3d d_r = p.p_r / p.p_r.norm();
      const Eigen::Vector3d d_b = R_br * d_r;
      // Azimuth about the radar's z, elevation towards it (x boresight, y left, z up).
      const double az = std::atan2(d_r.y(), d_r.x()), el = std::asin(std::clamp(d_r.z(), -1.0, 1.0));
      const Eigen::Vector3d t_az(-std::sin(az), std::cos(az), 0.0);
      const Eigen::Vector3d t_el(-std::sin(el) * std::cos(az), -std::sin(el) * std::sin(az), std::cos(el));
      rows.push_back({-d_b, p.doppler + d_b.dot(known_velocity_b), (radar.T_br * p.p_r).cast<float>(),
                      R_br * t_az, R_br * t_el, bin,
                      zero_removed ? d_b.dot(known_velocity_b) : std::numeric_limits<double>::quiet_NaN()});
    }
  }
  return solveRows(rows, stats);
}

double EgoVelocitySolver::quantizationOf(int radar_id, const std::vector<RadarPoint>& points) {
  if (options_.quantization_iterations == 0) return 0.0;
  if (options_.doppler_quantization >= 0.0) return options_.doppler_quantization;
  double& known = detected_bin_[static_cast<std::size_t>(radar_id)];
  const double bin = detectDopplerBin(points, known);
  if (bin > 0.0) known = bin;
  return bin;
}

double EgoVelocitySolver::residualChi2(const std::vector<Row>& rows, const std::vector<int>& idx,
                                       const Eigen::Vector3d& v) const {
  const double sd2 = std::max(options_.doppler_bin_sigma, options_.doppler_sigma) *
                     std::max(options_.doppler_bin_sigma, options_.doppler_sigma);
  const double sa2 = options_.azimuth_sigma * options_.azimuth_sigma;
  const double se2 = options_.elevation_sigma * options_.elevation_sigma;
  double chi2 = 0.0;
  for (int i : idx) {
    const Row& r = rows[static_cast<std::size_t>(i)];
    const double ta = r.t_az.dot(v), te = r.t_el.dot(v), e = r.h.dot(v) - r.y;
    chi2 += e * e / (sd2 + r.bin * r.bin / 12.0 + sa2 * ta * ta + se2 * te * te);
  }
  return chi2;
}

bool EgoVelocitySolver::refineQuantized(const std::vector<Row>& rows, const std::vector<int>& idx,
                                        Eigen::Vector3d* v, double* condition) const {
  bool any = false;
  for (int i : idx) any = any || rows[static_cast<std::size_t>(i)].bin > 0.0;
  if (!any) return true;
  std::vector<Row> expected = rows;
  const double sd2 = options_.doppler_bin_sigma * options_.doppler_bin_sigma;
  const double sa2 = options_.azimuth_sigma * options_.azimuth_sigma;
  const double se2 = options_.elevation_sigma * options_.elevation_sigma;
  for (int it = 0; it < options_.quantization_iterations; ++it) {
    for (int i : idx) {
      const Row& r = rows[static_cast<std::size_t>(i)];
      if (!(r.bin > 0.0)) continue;
      // E-step: mean of N(mu, s^2) given the value fell into [y - bin/2, y + bin/2]; s includes what
      // the angle noise does to the Doppler at this speed.
      const double mu = r.h.dot(*v);
      const double ta = r.t_az.dot(*v), te = r.t_el.dot(*v);
      const double s = std::sqrt(sd2 + sa2 * ta * ta + se2 * te * te);
      double y = binnedDopplerMean(r.y, r.bin, mu, s);
      if (std::isfinite(r.y_zero)) y += zeroBinSelectionShift(r.y_zero, r.bin, mu, s);
      expected[static_cast<std::size_t>(i)].y = y;
    }
    Eigen::Vector3d next;
    if (!fit(expected, idx,
             options_.method == EgoVelocityMethod::kRansac ? EgoVelocityMethod::kLeastSquares
                                                           : options_.method,
             &next, condition))
      return false;
    const double step = (next - *v).norm();
    *v = next;
    if (step < 1e-5) break;
  }
  return true;
}

bool EgoVelocitySolver::fit(const std::vector<Row>& rows, const std::vector<int>& idx,
                            EgoVelocityMethod method, Eigen::Vector3d* v, double* condition) const {
  Eigen::Matrix3d HtH = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Hty = Eigen::Vector3d::Zero();
  for (int i : idx) {
    const Row& r = rows[static_cast<std::size_t>(i)];
    HtH += r.h * r.h.transpose();
    Hty += r.h * r.y;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(HtH);
  const double lmin = std::max(eig.eigenvalues()(0), 0.0);
  const double lmax = eig.eigenvalues()(2);
  *condition = lmin > 0.0 ? std::sqrt(lmax / lmin) : std::numeric_limits<double>::infinity();
  if (!(lmax > 0.0) || *condition > options_.max_condition) return false;
  if (method == EgoVelocityMethod::kErrorsInVariables) {
    // Angle noise on unit directions: E[h h^T] = c^2 h0 h0^T + sa^2 t_az t_az^T + se^2 t_el t_el^T and
    // E[h] = c h0 with c = 1 - (sa^2 + se^2) / 2. Removing the tangent terms and the shrinkage
    // leaves a solve unbiased to second order in the angle noise.
    const double sa2 = options_.azimuth_sigma * options_.azimuth_sigma;
    const double se2 = options_.elevation_sigma * options_.elevation_sigma;
    Eigen::Matrix3d A = HtH;
    for (int i : idx) {
      const Row& r = rows[static_cast<std::size_t>(i)];
      A -= sa2 * r.t_az * r.t_az.transpose() + se2 * r.t_el * r.t_el.transpose();
    }
    Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
    *v = (1.0 - 0.5 * (sa2 + se2)) * ldlt.solve(Hty);
    return v->allFinite();
  }
  if (method != EgoVelocityMethod::kTotalLeastSquares) {
    *v = eig.eigenvectors() * (eig.eigenvectors().transpose() * Hty).cwiseQuotient(eig.eigenvalues());
    return true;
  }
  // Errors in variables: scale the Doppler column so its noise matches the direction noise,
  // then take the right singular vector of the smallest singular value of [H, s y].
  const double s = options_.direction_sigma / options_.doppler_sigma;
  Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
  for (int i : idx) {
    const Row& r = rows[static_cast<std::size_t>(i)];
    Eigen::Vector4d a;
    a << r.h, s * r.y;
    A += a * a.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig4(A);
  const Eigen::Vector4d z = eig4.eigenvectors().col(0);
  if (std::abs(z(3)) < 1e-9) return false;
  *v = -z.head<3>() / (s * z(3));
  return v->allFinite();
}

std::vector<int> EgoVelocitySolver::ransacInliers(const std::vector<Row>& rows) {
  const int n = static_cast<int>(rows.size());
  const double p_out = options_.ransac_outlier_probability;
  const int iterations = static_cast<int>(std::ceil(std::log(1.0 - options_.ransac_success_probability) /
                                                    std::log(1.0 - std::pow(1.0 - p_out, 3))));
  std::uniform_int_distribution<int> pick(0, n - 1);
  const auto isInlier = [&](const Row& r, const Eigen::Vector3d& v) {
    return std::abs(r.h.dot(v) - r.y) < options_.ransac_inlier_threshold;
  };
  // The hypotheses are only counted; the best one's inliers are listed once at the end.
  int best_count = 0;
  Eigen::Vector3d best_v = Eigen::Vector3d::Zero();
  for (int it = 0; it < iterations; ++it) {
    const std::array<int, 3> sample{pick(rng_), pick(rng_), pick(rng_)};  // drawn left to right
    if (sample[0] == sample[1] || sample[0] == sample[2] || sample[1] == sample[2]) continue;
    Eigen::Matrix3d H;
    Eigen::Vector3d y;
    for (std::size_t k = 0; k < 3; ++k) {
      H.row(static_cast<int>(k)) = rows[static_cast<std::size_t>(sample[k])].h.transpose();
      y(static_cast<int>(k)) = rows[static_cast<std::size_t>(sample[k])].y;
    }
    Eigen::FullPivLU<Eigen::Matrix3d> lu(H);
    if (lu.rank() < 3) continue;
    const Eigen::Vector3d v = lu.solve(y);
    int count = 0;
    for (const Row& r : rows) count += isInlier(r, v) ? 1 : 0;
    if (count > best_count) {
      best_count = count;
      best_v = v;
    }
  }
  std::vector<int> out;
  for (int i = 0; i < n; ++i)
    if (best_count < 3 || isInlier(rows[static_cast<std::size_t>(i)], best_v)) out.push_back(i);
  return out;
}

EgoVelocityResult EgoVelocitySolver::solveRows(const std::vector<Row>& rows, RunStats* stats) {
  EgoVelocityResult res;
  res.n_points = static_cast<int>(rows.size());
  const int n = res.n_points;

  // Zero velocity: with TI static clutter removal a standing robot sees few points, all ~0 Doppler.
  int n_zero = 0;
  for (const Row& r : rows) n_zero += std::abs(r.y) < options_.zero_doppler_abs ? 1 : 0;
  const bool looks_static = n >= options_.zero_min_points &&
                            static_cast<double>(n_zero) >= options_.zero_fraction * static_cast<double>(n);

  std::vector<int> idx;
  if (options_.method == EgoVelocityMethod::kRansac && n >= options_.min_points) {
    idx = ransacInliers(rows);
  } else {
    for (int i = 0; i < n; ++i) idx.push_back(i);
  }
  // Outliers are gated on plain least squares (TLS is not robust to them); the configured
  // estimator then solves on the inliers.
  const EgoVelocityMethod gate_method = EgoVelocityMethod::kLeastSquares;

  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  double condition = 0.0;
  bool solved =
      static_cast<int>(idx.size()) >= options_.min_points && fit(rows, idx, gate_method, &v, &condition);
  for (int iter = 0; solved && iter < options_.outlier_iterations; ++iter) {
    std::vector<double> abs_res;
    abs_res.reserve(idx.size());
    for (int i : idx)
      abs_res.push_back(
          std::abs(rows[static_cast<std::size_t>(i)].h.dot(v) - rows[static_cast<std::size_t>(i)].y));
    std::vector<double> sorted = abs_res;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
    const double robust_sigma = std::max(1.4826 * sorted[sorted.size() / 2], options_.doppler_sigma);
    const double gate = std::max(options_.outlier_sigmas * robust_sigma, options_.outlier_min_abs);
    std::vector<int> kept;
    for (std::size_t k = 0; k < idx.size(); ++k)
      if (abs_res[k] <= gate) kept.push_back(idx[k]);
    if (kept.size() == idx.size()) break;
    if (static_cast<int>(kept.size()) < options_.min_points) {
      solved = false;
      break;
    }
    idx = std::move(kept);
    solved = fit(rows, idx, gate_method, &v, &condition);
  }
  if (solved && options_.method != gate_method && options_.method != EgoVelocityMethod::kRansac)
    solved = fit(rows, idx, options_.method, &v, &condition);
  if (solved) solved = refineQuantized(rows, idx, &v, &condition);
  res.condition = condition;
  const int dof = static_cast<int>(idx.size()) - 3;
  // Not on standstill slots: their all-zero Doppler fits any noise level and would drag the median down.
  if (solved && !looks_static && options_.residual_test_z > 0.0 && dof > 0) {
    // Wilson-Hilferty quantile of chi-square with dof degrees of freedom.
    const double c = 2.0 / (9.0 * dof);
    const double quantile = dof * std::pow(1.0 - c + options_.residual_test_z * std::sqrt(c), 3);
    // Against the median of chi2 / dof over past slots, so the test follows the noise actually seen
    // (another radar, rougher ground) instead of trusting the configured sigmas.
    // The margin (4x in variance, 2x in rms) keeps this a test for gross inconsistency only.
    constexpr double kMargin = 4.0;
    const double chi2 = residualChi2(rows, idx, v);
    const double typical = std::exp(log_typical_chi2_per_dof_);
    if (dof >= 3) {
      // Sign steps on the log: a running median, with shrinking steps at first so it settles fast.
      const double step = std::max(0.02, 1.0 / (1.0 + residual_tests_++));
      log_typical_chi2_per_dof_ += chi2 > typical * dof ? step : -step;
    }
    if (chi2 > kMargin * quantile * typical) {
      solved = false;
      if (stats) stats->count("ego_velocity/residual_test_failed");
    }
  }

  if (stats) stats->count("reject/doppler_outlier", static_cast<std::int64_t>(rows.size() - idx.size()));
  if (!solved) {
    if (looks_static) {
      // Too few or ill-placed points, but all of them say zero: standstill without a full solve.
      res.status = EgoVelocityResult::Status::kStatic;
      res.v_b.setZero();
      res.cov = Eigen::Matrix3d::Identity() * options_.doppler_sigma * options_.doppler_sigma;
      res.n_inliers = n;
      for (const Row& r : rows) res.inliers_b.push_back(r.p_b);
      return res;
    }
    res.status = static_cast<int>(idx.size()) < options_.min_points ? EgoVelocityResult::Status::kTooFewPoints
                                                                    : EgoVelocityResult::Status::kDegenerate;
    return res;
  }

  Eigen::Matrix3d HtH = Eigen::Matrix3d::Zero();
  double rss = 0.0;
  for (int i : idx) {
    const Row& r = rows[static_cast<std::size_t>(i)];
    HtH += r.h * r.h.transpose();
    const double e = r.h.dot(v) - r.y;
    rss += e * e;
    res.inliers_b.push_back(r.p_b);
  }
  const int m = static_cast<int>(idx.size());
  const double sigma2 =
      std::max(m > 3 ? rss / (m - 3) : 0.0, options_.doppler_sigma * options_.doppler_sigma);
  res.v_b = v;
  res.cov = sigma2 * HtH.inverse() +
            Eigen::Matrix3d::Identity() * options_.velocity_sigma_offset * options_.velocity_sigma_offset;
  res.n_inliers = m;
  res.residual_rms = std::sqrt(rss / m);
  res.status = looks_static && v.norm() < options_.zero_doppler_abs ? EgoVelocityResult::Status::kStatic
                                                                    : EgoVelocityResult::Status::kOk;
  return res;
}

}  // namespace mrio
