#include "mrio/estimators/ekf_rio/manhattan_yaw.h"

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio {

std::string ManhattanYawOptions::validate() const {
  if (!(min_dist >= 0.0 && max_dist > min_dist)) return "yaw_aiding: need 0 <= min_dist < max_dist";
  if (!(elevation_thresh_deg > 0.0 && elevation_thresh_deg <= 90.0))
    return "yaw_aiding.elevation_thresh_deg must be in (0, 90]";
  if (!(min_v_xy >= 0.0)) return "yaw_aiding.min_v_xy must be >= 0";
  if (!(n_init >= 1 && n_init <= 1000000)) return "yaw_aiding.n_init must be in [1, 1e6]";
  if (!(min_n_peak >= 0)) return "yaw_aiding.min_n_peak must be >= 0";
  if (!(n_gaussian >= 1 && n_gaussian <= 89)) return "yaw_aiding.n_gaussian must be in [1, 89]";
  if (!(gaussian_sigma > 0.0)) return "yaw_aiding.gaussian_sigma must be > 0";
  if (!(init_inlier_thresh_deg > 0.0)) return "yaw_aiding.init_inlier_thresh_deg must be > 0";
  if (!(yaw_inlier_thresh_deg > 0.0)) return "yaw_aiding.yaw_inlier_thresh_deg must be > 0";
  if (!(outlier_percentil >= 0.0 && outlier_percentil < 1.0))
    return "yaw_aiding.outlier_percentil must be in [0, 1)";
  if (!(sigma_yaw_deg > 0.0)) return "yaw_aiding.sigma_yaw_deg must be > 0";
  return "";
}

void visitOptions(OptionsVisitor& v, ManhattanYawOptions& o) {
  v.field("enabled", o.enabled);
  v.field("min_snr", o.min_snr);
  v.field("min_dist", o.min_dist);
  v.field("max_dist", o.max_dist);
  v.field("elevation_thresh_deg", o.elevation_thresh_deg);
  v.field("min_v_xy", o.min_v_xy);
  v.field("n_init", o.n_init);
  v.field("min_n_peak", o.min_n_peak);
  v.field("n_gaussian", o.n_gaussian);
  v.field("gaussian_sigma", o.gaussian_sigma);
  v.field("init_inlier_thresh_deg", o.init_inlier_thresh_deg);
  v.field("yaw_inlier_thresh_deg", o.yaw_inlier_thresh_deg);
  v.field("outlier_percentil", o.outlier_percentil);
  v.field("sigma_yaw_deg", o.sigma_yaw_deg);
}

namespace {

/// x modulo `period`, in [-period / 2, period / 2).
double wrapCentered(double x, double period) { return x - period * std::floor(x / period + 0.5); }

}  // namespace

ManhattanYawAid::ManhattanYawAid(const ManhattanYawOptions& options)
    : options_(validatedOptions(options, "ekf-rio yaw_aiding options")) {
  // Four unit peaks 90 deg apart (271 taps), smoothed by the Gaussian (x_rio getConvKernel).
  const int half = options_.n_gaussian / 2;
  Eigen::VectorXd comb = Eigen::VectorXd::Zero(271);
  for (int k = 0; k < 4; ++k) comb[90 * k] = 1.0;
  Eigen::VectorXd gaussian(2 * half + 1);
  for (int i = 0; i < gaussian.size(); ++i) {
    const double x = i - half;
    gaussian[i] = std::exp(-0.5 * std::pow(x / options_.gaussian_sigma, 2)) /
                  (options_.gaussian_sigma * std::sqrt(2.0 * M_PI));
  }
  kernel_ = Eigen::VectorXd::Zero(comb.size() + gaussian.size() - 1);  // full convolution
  for (int i = 0; i < comb.size(); ++i)
    for (int j = 0; j < gaussian.size(); ++j) kernel_[i + j] += comb[i] * gaussian[j];
}

std::optional<std::vector<Eigen::Vector3d>> ManhattanYawAid::filtered(
    const std::vector<Detection>& inliers, const Eigen::Matrix3d& R_wb, const Eigen::Vector3d& v_w,
    const Eigen::Matrix3d& R_br, std::vector<Eigen::Vector3d>* kept_p_r) const {
  if (!(v_w.head<2>().norm() > options_.min_v_xy)) return std::nullopt;
  std::vector<Eigen::Vector3d> out;
  const double ele_max = options_.elevation_thresh_deg * kRadPerDeg;
  for (const Detection& d : inliers) {
    const double r = d.p_r.norm();
    if (!(r > options_.min_dist && r < options_.max_dist && d.snr > options_.min_snr)) continue;
    const Eigen::Vector3d b = R_br * d.p_r;  // rotation only, as x_rio's p_body
    const Eigen::Vector3d n = R_wb * b;
    if (!(std::abs(std::asin(std::clamp(n.z() / r, -1.0, 1.0))) < ele_max)) continue;
    // x_rio's azimuth test: "30 < |azi_b| < 150" is always true as written (a chained comparison),
    // so a horizontal speed along the world x axis admits every detection; along y only those
    // within 60 deg of the body's x axis.
    const bool along_x = std::abs(v_w.x()) > options_.min_v_xy;
    const bool along_y =
        std::abs(v_w.y()) > options_.min_v_xy && std::abs(std::atan2(b.y(), b.x())) < M_PI / 3.0;
    if (!(along_x || along_y)) continue;
    out.push_back(n);
    if (kept_p_r) kept_p_r->push_back(d.p_r);
  }
  return out;
}

void ManhattanYawAid::tryInitialize(const std::vector<Eigen::Matrix3d>& R_br_by_radar) {
  // World azimuths [deg, 0..360) of the candidates with each radar's current extrinsic (x_rio
  // re-rotates every candidate with the extrinsic of the radar whose scan triggers this; for a rig
  // whose radars differ in yaw by multiples of 90 deg that is the same modulo 90).
  std::vector<double> angles;
  angles.reserve(candidates_.size());
  Eigen::VectorXd hist = Eigen::VectorXd::Zero(360);
  const auto bin = [](double deg) {
    const double w = deg - 359.0 * std::floor(deg / 359.0);  // x_rio wrapToPositive(angle, 359)
    return std::min(359, static_cast<int>(w + 0.5));
  };
  for (const Candidate& c : candidates_) {
    const Eigen::Vector3d n = c.R_wb * (R_br_by_radar.at(static_cast<std::size_t>(c.radar_id)) * c.p_r);
    double a = std::atan2(n.y(), n.x()) / kRadPerDeg;
    a -= 360.0 * std::floor(a / 360.0);
    angles.push_back(a);
    hist[bin(a)] += 1.0;
  }
  Eigen::Index max_bin = 0;
  hist.maxCoeff(&max_bin);
  Eigen::VectorXd shifted = Eigen::VectorXd::Zero(360);
  for (double a : angles) shifted[bin(a - static_cast<double>(max_bin) + 45.0)] += 1.0;
  // "Valid" convolution: the kernel slid over the shifted histogram.
  const Eigen::Index n_conv = shifted.size() - kernel_.size() + 1;
  if (n_conv < 1) return;
  Eigen::Index best = 0;
  double peak = -1.0;
  for (Eigen::Index i = 0; i < n_conv; ++i) {
    const double c = shifted.segment(i, kernel_.size()).dot(kernel_.reverse());
    if (c > peak) {
      peak = c;
      best = i;
    }
  }
  if (!(peak > options_.min_n_peak)) return;
  const double shift = static_cast<double>(best + options_.n_gaussian / 2);
  const double gamma_raw = wrapCentered(shift + static_cast<double>(max_bin) - 45.0, 90.0);
  double sum = 0.0;
  int n = 0;
  for (double a : angles) {
    const double d = wrapCentered(a - gamma_raw, 90.0);
    if (std::abs(d) < options_.init_inlier_thresh_deg) {
      sum += d;
      ++n;
    }
  }
  gamma_ = wrapCentered((gamma_raw + (n > 0 ? sum / n : 0.0)) * kRadPerDeg, M_PI / 2.0);
  initialized_ = true;
  candidates_.clear();
  candidates_.shrink_to_fit();
}

std::optional<double> ManhattanYawAid::measure(int radar_id, const std::vector<Detection>& inliers,
                                               const Eigen::Matrix3d& R_wb, const Eigen::Vector3d& v_w,
                                               const std::vector<Eigen::Matrix3d>& R_br_by_radar) {
  const Eigen::Matrix3d& R_br = R_br_by_radar.at(static_cast<std::size_t>(radar_id));
  if (!initialized_) {
    std::vector<Eigen::Vector3d> p_r;
    if (!filtered(inliers, R_wb, v_w, R_br, &p_r)) return std::nullopt;
    for (const Eigen::Vector3d& p : p_r) candidates_.push_back({radar_id, p, R_wb});
    // x_rio keeps every detection and retries at every scan, quadratic in a long run without right
    // angles; the newest kMaxCandidates are plenty for the histogram.
    if (candidates_.size() > kMaxCandidates)
      candidates_.erase(candidates_.begin(),
                        candidates_.begin() + static_cast<long>(candidates_.size() - kMaxCandidates));
    if (++n_init_scans_ > options_.n_init) tryInitialize(R_br_by_radar);
    if (!initialized_) return std::nullopt;
  }
  const auto dirs = filtered(inliers, R_wb, v_w, R_br, nullptr);
  if (!dirs || dirs->empty()) return std::nullopt;
  // The detection nearest an axis is taken to lie on it: the yaw that puts it there, on the branch
  // (mod 90 deg) nearest the clone's.
  double best = M_PI;
  for (const Eigen::Vector3d& n : *dirs) {
    const double d = wrapCentered(gamma_ - std::atan2(n.y(), n.x()), M_PI / 2.0);
    if (std::abs(d) < std::abs(best)) best = d;
  }
  if (!(std::abs(best) < options_.yaw_inlier_thresh_deg * kRadPerDeg)) return std::nullopt;
  return yawOf(R_wb) + best;
}

}  // namespace mrio
