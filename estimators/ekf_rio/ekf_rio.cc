#include "mrio/estimators/ekf_rio/ekf_rio.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio {

namespace {

/// Quantile of the chi-square distribution with 1 or 3 degrees of freedom (bisection on its CDF).
double chi2Quantile(int dof, double p) {
  const auto cdf = [dof](double x) {
    const double c1 = std::erf(std::sqrt(0.5 * x));
    return dof == 1 ? c1 : c1 - std::sqrt(2.0 * x / M_PI) * std::exp(-0.5 * x);
  };
  double lo = 0.0, hi = 200.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (cdf(mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

std::string EkfRioOptions::validate() const {
  for (const std::string& e : {radar.validate(), standstill.validate(), yaw_aiding.validate()})
    if (!e.empty()) return e;
  if (published_defaults != "auto" && published_defaults != "ekf_rio" && published_defaults != "x_rio")
    return "published_defaults must be auto, ekf_rio or x_rio";
  if (!(outlier_percentil_radar >= 0.0 && outlier_percentil_radar < 1.0))
    return "outlier_percentil_radar must be in [0, 1)";
  if (!(outlier_percentil_radar_slow_divisor >= 1.0 && outlier_percentil_radar_slow_divisor < 1e6))
    return "outlier_percentil_radar_slow_divisor must be in [1, 1e6)";
  if (!(radar_frame_ms >= 0.0 && radar_frame_ms < 1000.0)) return "radar_frame_ms must be in [0, 1000)";
  if (clone_timing != "imu_sample" && clone_timing != "exact")
    return "clone_timing must be imu_sample or exact";
  if (init_mode != "standstill" && init_mode != "fixed") return "init_mode must be standstill or fixed";
  if (!(init_duration_s > 0.0)) return "init_duration_s must be > 0";
  if (!(g_n > 0.0)) return "g_n must be > 0";
  if (!(sigma_altimeter > 0.0)) return "sigma_altimeter must be > 0";
  if (!std::isfinite(b_0_alt)) return "b_0_alt must be finite";
  for (double s : {sigma_p, sigma_v, sigma_roll_pitch_deg, sigma_yaw_deg, sigma_b_a, sigma_b_w_deg, sigma_t_d,
                   sigma_b_alt})
    if (!(s >= 0.0)) return "initial sigmas must be >= 0";
  if (!(sigma_l_b_r.minCoeff() >= 0.0 && sigma_eul_b_r_deg.minCoeff() >= 0.0))
    return "sigma_l_b_r and sigma_eul_b_r_deg must be >= 0";
  for (double s :
       {noise_psd_a, noise_psd_w_deg, noise_psd_b_a, noise_psd_b_w_deg, noise_psd_t_d, noise_psd_b_alt})
    if (!(s >= 0.0)) return "noise PSDs must be >= 0";
  if (!(static_accel_thresh >= 0.0 && static_gyro_thresh >= 0.0)) return "static thresholds must be >= 0";
  if (!(max_imu_gap_s > 0.0)) return "max_imu_gap_s must be > 0";
  return "";
}

void visitOptions(OptionsVisitor& v, EkfRioOptions& o) {
  v.choice("published_defaults", o.published_defaults, {"auto", "ekf_rio", "x_rio"});
  v.section("radar", [&](OptionsVisitor& s) { visitOptions(s, o.radar); });
  v.section("standstill", [&](OptionsVisitor& s) { visitOptions(s, o.standstill); });
  v.field("outlier_percentil_radar", o.outlier_percentil_radar);
  v.field("outlier_percentil_radar_slow_divisor", o.outlier_percentil_radar_slow_divisor);
  v.section("yaw_aiding", [&](OptionsVisitor& s) { visitOptions(s, o.yaw_aiding); });
  v.field("use_w", o.use_w);
  v.field("radar_frame_ms", o.radar_frame_ms);
  v.field("clone_timing", o.clone_timing);
  v.field("estimate_extrinsics", o.estimate_extrinsics);
  v.field("estimate_time_offset", o.estimate_time_offset);
  v.field("altimeter_update", o.altimeter_update);
  v.field("sigma_altimeter", o.sigma_altimeter);
  v.choice("init_mode", o.init_mode, {"standstill", "fixed"});
  v.field("init_duration_s", o.init_duration_s);
  v.field("calib_gyro", o.calib_gyro);
  v.field("g_n", o.g_n);
  v.field("b_0_a", o.b_0_a);
  v.field("b_0_w_deg", o.b_0_w_deg);
  v.field("t_d_0", o.t_d_0);
  v.field("b_0_alt", o.b_0_alt);
  v.field("sigma_p", o.sigma_p);
  v.field("sigma_v", o.sigma_v);
  v.field("sigma_roll_pitch_deg", o.sigma_roll_pitch_deg);
  v.field("sigma_yaw_deg", o.sigma_yaw_deg);
  v.field("sigma_b_a", o.sigma_b_a);
  v.field("sigma_b_w_deg", o.sigma_b_w_deg);
  v.field("sigma_l_b_r", o.sigma_l_b_r);
  v.field("sigma_eul_b_r_deg", o.sigma_eul_b_r_deg);
  v.field("sigma_t_d", o.sigma_t_d);
  v.field("sigma_b_alt", o.sigma_b_alt);
  v.field("noise_psd_a", o.noise_psd_a);
  v.field("noise_psd_w_deg", o.noise_psd_w_deg);
  v.field("noise_psd_b_a", o.noise_psd_b_a);
  v.field("noise_psd_b_w_deg", o.noise_psd_b_w_deg);
  v.field("noise_psd_t_d", o.noise_psd_t_d);
  v.field("noise_psd_b_alt", o.noise_psd_b_alt);
  v.field("static_accel_thresh", o.static_accel_thresh);
  v.field("static_gyro_thresh", o.static_gyro_thresh);
  v.field("max_imu_gap_s", o.max_imu_gap_s);
}

EkfRioOptions xRioPublishedOptions() {
  // x_rio/config/x_rio_demo_params.yaml (commit 753097b), the file x_rio_demo.launch loads;
  // unlisted there: the dynamic-reconfigure defaults of x_rio/cfg/cfg_x_rio/x_rio.py.
  EkfRioOptions o;
  o.published_defaults = "x_rio";
  o.radar.min_dist = 0.5;
  o.radar.elevation_thresh_deg = 45.0;
  o.radar.filter_min_z = -1.0;
  o.radar.filter_max_z = 1.0;
  o.radar.filter_z_level = true;
  o.radar.sigma_offset = Eigen::Vector3d::Constant(0.05);
  o.radar.max_sigma = Eigen::Vector3d::Constant(0.25);
  o.radar.use_diagonal_noise = false;
  o.radar.outlier_prob = 0.5;
  o.radar.success_prob = 0.99999;
  o.outlier_percentil_radar_slow_divisor = 100.0;
  o.yaw_aiding.enabled = true;  // radar_yaw_update: True; the yaw_aiding_* values are the struct's
  o.radar_frame_ms = 0.0;       // not in the params file; the cfg default 0: the clone at the trigger
  o.altimeter_update = false;
  o.sigma_roll_pitch_deg = 2.0;
  o.sigma_b_a = 0.1;
  o.sigma_l_b_r = Eigen::Vector3d::Constant(0.0151);
  o.sigma_eul_b_r_deg = Eigen::Vector3d::Constant(0.15);
  o.sigma_b_alt = 0.0;
  o.noise_psd_b_w_deg = 0.000005;
  o.noise_psd_b_alt = 0.00001;
  return o;
}

std::string resolvePublishedDefaults(const std::string& choice, std::size_t n_radars) {
  if (choice == "auto") return n_radars > 1 ? "x_rio" : "ekf_rio";
  return choice;
}

EkfRio::EkfRio(const EkfRioOptions& options, const Rig& rig)
    : options_(validatedOptions(options, "ekf-rio options")),
      rig_(rig),
      imu_frontend_(rig.T_bi),
      standstill_(options.standstill) {
  if (rig.radars.empty()) throw std::invalid_argument("ekf-rio: the rig has no radar");
  for (std::size_t i = 0; i < rig.radars.size(); ++i) {
    EkfRioRadarOptions ro = options.radar;
    ro.ransac_seed += static_cast<int>(i);
    frontends_.emplace_back(ro, options.yaw_aiding.enabled);  // the aid gates on the inliers' SNR
    moving_confirmations_.emplace_back();
    radars_.push_back({rig.radars[i].T_br, options.t_d_0});
  }
  base_dim_ = kNav + kPerRadar * static_cast<int>(rig.radars.size());
  gate_chi2_ =
      options.outlier_percentil_radar > 0.001 ? chi2Quantile(3, 1.0 - options.outlier_percentil_radar) : 0.0;
  gate_chi2_slow_ = gate_chi2_ > 0.0 ? chi2Quantile(3, 1.0 - options.outlier_percentil_radar /
                                                                 options.outlier_percentil_radar_slow_divisor)
                                     : 0.0;
  if (options.yaw_aiding.enabled) {
    yaw_aid_.emplace(options.yaw_aiding);
    // x_rio updateWithOutlierRejection: no gate at a percentile of 1e-5 or less.
    const double p = options.yaw_aiding.outlier_percentil;
    yaw_gate_chi2_ = p > 1e-5 ? chi2Quantile(1, 1.0 - p) : 0.0;
  }
  // (A run config resolves "auto" before the estimator is made: estimatorSettingsFor.)
  if (options.published_defaults == "x_rio")
    notes_.push_back("published defaults: x-RIO's, the multi-radar filter (x_rio_demo_params.yaml)");
  else if (options.published_defaults == "ekf_rio")
    notes_.push_back("published defaults: EKF-RIO's (ekf_rio_default.yaml)");
}

StandstillDetector::RadarVerdict EkfRio::radarVerdict(const RioRadarVelocity& est, int radar_id,
                                                      Timestamp t) {
  using Verdict = StandstillDetector::RadarVerdict;
  MotionConfirmation& confirmation = moving_confirmations_[static_cast<std::size_t>(radar_id)];
  const Verdict verdict = est.status == RioRadarVelocity::Status::kZeroVelocity ? Verdict::kStatic
                          : est.status == RioRadarVelocity::Status::kOk
                              ? standstill_.verdictForSpeed(est.v_r.norm())
                              : Verdict::kNone;
  if (verdict != Verdict::kMoving) {
    confirmation.reset();
    return verdict;
  }
  // A robot at rest behind static clutter removal shows a radar only ghosts and passers-by, whose
  // solve may read metres per second: "moving" needs that radar's next solve to agree (seed-5
  // Pixhawk loop: 5.4 m/s from 4 of 5 points ended the initial standstill 4.4 s early, and the
  // filter, integrating the IMU with no radar to hold it, left the gate for good: 66 m).
  if (!confirmation.confirm(t, est.v_r, est.cov)) {
    stats_.count("standstill/unconfirmed_moving_verdicts");
    return Verdict::kNone;
  }
  return verdict;
}

// ---- initialisation ------------------------------------------------------------------------------

void EkfRio::tryInitialize(const BodyImu& imu) {
  if (options_.init_mode == "fixed") {
    // The published filters: average the first init_duration_s of IMU data, whatever happens in it.
    if (init_n_ == 0) init_since_ = imu.t;
    init_sum_a_ += imu.accel_b;
    init_sum_g_ += imu.gyro_b;
    ++init_n_;
    const double T = toSeconds(imu.t - init_since_);
    if (T > options_.init_duration_s) {
      std::ostringstream how;
      how << "initialised at t=" << formatTime(imu.t) << " after the fixed initial static period of "
          << options_.init_duration_s << " s (init_mode fixed, " << init_n_ << " IMU samples averaged)";
      initialize(imu.t, init_sum_a_ / init_n_, init_sum_g_ / init_n_, init_n_, T, how.str());
    }
    return;
  }
  // Detected standstill: average the IMU over it, up to init_duration_s, and start when it ends.
  const bool is_static = standstill_.isStatic(imu.t);
  const Timestamp window = fromSeconds(options_.standstill.window_s);
  if (is_static) {
    if (init_n_ == 0) init_since_ = imu.t;
    init_sum_a_ += imu.accel_b;
    init_sum_g_ += imu.gyro_b;
    ++init_n_;
    init_recent_.push_back(imu);
    while (init_recent_.size() > 1 && init_recent_.front().t < imu.t - window) init_recent_.pop_front();
    const double T = toSeconds(imu.t - init_since_);
    if (T >= options_.init_duration_s) {
      std::ostringstream how;
      how << "initialised at t=" << formatTime(imu.t) << " on the standstill detected in the data (init_mode "
          << "standstill): " << T << " s of IMU averaged (" << init_n_
          << " samples, the full init_duration_s); "
          << "roll/pitch from gravity, gyro bias from the mean; the published filters use the first "
          << options_.init_duration_s << " s of the recording whatever happens in it";
      initialize(imu.t, init_sum_a_ / init_n_, init_sum_g_ / init_n_, init_n_, T, how.str());
      init_recent_.clear();
    }
    return;
  }
  if (init_n_ == 0) return;
  // The standstill ended: leave out its last window (possibly moving already), start at the last
  // sample before it and replay the rest through the filter.
  std::vector<BodyImu> replay(init_recent_.begin(), init_recent_.end());
  int n = init_n_;
  Eigen::Vector3d sa = init_sum_a_, sg = init_sum_g_;
  for (const BodyImu& r : replay) {
    sa -= r.accel_b;
    sg -= r.gyro_b;
    --n;
  }
  init_recent_.clear();
  init_sum_a_.setZero();
  init_sum_g_.setZero();
  init_n_ = 0;
  const Timestamp t_end = replay.empty() ? imu.t : replay.front().t;
  const double T = toSeconds(t_end - init_since_);
  if (n < 2 || T < options_.standstill.init_static_s) return;  // too short: wait for another
  std::ostringstream how;
  how << "initialised at t=" << formatTime(t_end) << " on the standstill detected in the data (init_mode "
      << "standstill): " << T << " s of IMU averaged (" << n << " samples, until the rig moved); roll/pitch "
      << "from gravity, gyro bias from the mean; the published filters use the first "
      << options_.init_duration_s << " s of the recording whatever happens in it";
  initialize(t_end, sa / n, sg / n, n, T, how.str());
  // Replay the held-back samples (the first is the initial time itself).
  last_imu_ = replay.empty() ? std::optional<BodyImu>() : std::optional<BodyImu>(replay.front());
  for (std::size_t k = 1; k < replay.size(); ++k) {
    propagate(replay[k], replay[k].t);
    last_imu_ = replay[k];
    applyPressure();
  }
}

void EkfRio::initialize(Timestamp t, const Eigen::Vector3d& mean_accel, const Eigen::Vector3d& mean_gyro,
                        int samples, double duration_s, const std::string& how) {
  (void)samples;
  (void)duration_s;
  q_wb_ = attitudeFromGravity(mean_accel);
  p_w_.setZero();
  v_w_.setZero();
  b_a_ = options_.b_0_a;
  b_g_ = options_.b_0_w_deg * kRadPerDeg + (options_.calib_gyro ? mean_gyro : Eigen::Vector3d::Zero());
  g_w_ = Eigen::Vector3d(0.0, 0.0, -options_.g_n);
  for (std::size_t i = 0; i < radars_.size(); ++i) radars_[i] = {rig_.radars[i].T_br, options_.t_d_0};

  P_ = Eigen::MatrixXd::Zero(base_dim_, base_dim_);
  const auto setDiag = [&](int i, const Eigen::Vector3d& sigma) {
    P_.block<3, 3>(i, i) = sigma.cwiseAbs2().asDiagonal();
  };
  setDiag(kP, Eigen::Vector3d::Constant(options_.sigma_p));
  setDiag(kV, Eigen::Vector3d::Constant(options_.sigma_v));
  setDiag(kTheta, Eigen::Vector3d(options_.sigma_roll_pitch_deg, options_.sigma_roll_pitch_deg,
                                  options_.sigma_yaw_deg) *
                      kRadPerDeg);
  setDiag(kBa, Eigen::Vector3d::Constant(options_.sigma_b_a));
  setDiag(kBg, Eigen::Vector3d::Constant(options_.sigma_b_w_deg * kRadPerDeg));
  P_(kBalt, kBalt) = options_.sigma_b_alt * options_.sigma_b_alt;
  for (int i = 0; i < static_cast<int>(radars_.size()); ++i) {
    const int r = radarIndex(i);
    if (options_.estimate_extrinsics) {
      setDiag(r, options_.sigma_l_b_r);
      setDiag(r + 3, options_.sigma_eul_b_r_deg * kRadPerDeg);
    }
    if (options_.estimate_time_offset) P_(r + 6, r + 6) = options_.sigma_t_d * options_.sigma_t_d;
  }
  t_filter_ = t;
  initialized_ = true;
  notes_.push_back(how);
  stats_.count("init/time_ns", t);
  setBaroReference(t);
}

// ---- propagation -------------------------------------------------------------------------------

bool EkfRio::isStaticImu(const Eigen::Vector3d& f, const Eigen::Vector3d& w) const {
  return (f + q_wb_.conjugate() * g_w_).norm() < options_.static_accel_thresh &&
         w.norm() < options_.static_gyro_thresh;
}

void EkfRio::addImu(const ImuSample& raw) {
  const BodyImu imu = imu_frontend_.toBody(raw);
  if (last_imu_ && imu.t <= last_imu_->t) {
    stats_.count("imu/out_of_order_dropped");
    return;
  }
  stats_.count("imu/samples");
  if (!last_imu_) t_first_imu_ = imu.t;
  standstill_.setGyroBias(b_g_, initialized_);
  standstill_.addImu(imu.t, imu.accel_b, imu.gyro_b);
  if (!initialized_) {
    tryInitialize(imu);
    if (!initialized_ || t_filter_ >= imu.t) {
      last_imu_ = imu;
      if (initialized_) applyPressure();
      return;
    }
  }
  {
    ScopedTimer timer(stats_, "imu_propagation");
    // Gyro samples inside each pending radar frame (from its trigger + time offset to its end).
    const Timestamp half_frame = fromSeconds(0.5e-3 * options_.radar_frame_ms);
    for (PendingScan& s : pending_)
      if (imu.t >= s.t_clone - half_frame && (imu.t <= s.t_update || s.gyro_count == 0)) {
        s.gyro_sum += imu.gyro_b;
        ++s.gyro_count;
      }
    // Clones at their scan times inside this IMU interval, then the rest of the interval; or, as
    // the published node (iterate(): |t_filter - trigger - frame / 2| < dt), at this sample.
    const bool at_sample = options_.clone_timing == "imu_sample";
    const Timestamp dt_sample = last_imu_ ? imu.t - last_imu_->t : 0;
    for (PendingScan& s : pending_) {
      if (s.cloned || (at_sample ? s.t_clone - dt_sample >= imu.t : s.t_clone > imu.t)) continue;
      if (at_sample) {
        propagate(imu, imu.t);
      } else if (s.t_clone > t_filter_) {
        propagate(imu, s.t_clone);
      }
      takeClone(s, imu.accel_b - b_a_, imu.gyro_b - b_g_);
      if (s.t_clone + (at_sample ? dt_sample : 0) < t_filter_) {
        // The scan came after its own time (negative time offset): clone now and let the
        // measurement extrapolate back with omega and the acceleration, as the time offset does.
        // (A clone up to a sample early or late is the published node's own timing.)
        s.clone_lag_s = toSeconds(s.t_clone - t_filter_);
        stats_.count("ekf_rio/late_clone");
      }
    }
    propagate(imu, imu.t);
    last_imu_ = imu;
  }
  // Barometer readings the filter time has reached (before the radar, as the published loop).
  applyPressure();
  // Radar updates whose frames have ended.
  for (std::size_t k = 0; k < pending_.size();) {
    if (pending_[k].cloned && pending_[k].t_update <= imu.t) {
      PendingScan s = std::move(pending_[k]);
      pending_.erase(pending_.begin() + static_cast<long>(k));
      processScan(s);
    } else {
      ++k;
    }
  }
}

void EkfRio::propagate(const BodyImu& imu, Timestamp t_to) {
  const double dt = toSeconds(t_to - t_filter_);
  if (!(dt > 0.0)) return;
  const double dt_sample = last_imu_ ? toSeconds(imu.t - last_imu_->t) : dt;
  if (dt_sample > options_.max_imu_gap_s && t_to == imu.t) stats_.count("imu/gaps_bridged");
  // Strapdown with the newest sample over its interval (as the published filter), rotation of the
  // specific force inside the step to first order.
  const Eigen::Vector3d f = imu.accel_b - b_a_;
  const Eigen::Vector3d w = imu.gyro_b - b_g_;
  // Static (time offset frozen): the EKF-RIO-TC per-sample test, or the standstill detector.
  is_static_ = isStaticImu(f, w) || standstill_.isStatic(imu.t);
  propagateCovariance(f, w, dt, dt_sample);
  const Eigen::Matrix3d R = q_wb_.toRotationMatrix();
  const Eigen::Matrix3d dR = expSO3(w * dt);
  const Eigen::Vector3d df = (dR - Eigen::Matrix3d::Identity()) * f;
  const Eigen::Vector3d dv = R * (dt * f + 0.5 * dt * df) + g_w_ * dt;
  p_w_ += v_w_ * dt + R * (0.5 * dt * dt * f + dt * dt / 6.0 * df) + 0.5 * g_w_ * dt * dt;
  v_w_ += dv;
  q_wb_ = (q_wb_ * expQuat(w * dt)).normalized();
  t_filter_ = t_to;
}

void EkfRio::propagateCovariance(const Eigen::Vector3d& f, const Eigen::Vector3d& w, double dt,
                                 double dt_sample) {
  // P <- Phi P Phi^T + Q with Phi = I + F dt on the navigation block (first order, as published);
  // applied as row then column operations so that calibration states and clones cost O(n).
  const Eigen::Matrix3d R = q_wb_.toRotationMatrix();
  const Eigen::Matrix3d A_vt = -R * skew(f) * dt;  // dv / dtheta
  const Eigen::Matrix3d A_vb = -R * dt;            // dv / db_a
  const Eigen::Matrix3d A_tt = -skew(w) * dt;      // dtheta / dtheta
  Eigen::MatrixXd& P = P_;
  // Rows.
  P.middleRows<3>(kP) += dt * P.middleRows<3>(kV);
  P.middleRows<3>(kV) += A_vt * P.middleRows<3>(kTheta) + A_vb * P.middleRows<3>(kBa);
  {
    const Eigen::Matrix<double, 3, Eigen::Dynamic> t =
        A_tt * P.middleRows<3>(kTheta) - dt * P.middleRows<3>(kBg);
    P.middleRows<3>(kTheta) += t;
  }
  // Columns.
  P.middleCols<3>(kP) += dt * P.middleCols<3>(kV);
  P.middleCols<3>(kV) += P.middleCols<3>(kTheta) * A_vt.transpose() + P.middleCols<3>(kBa) * A_vb.transpose();
  {
    const Eigen::Matrix<double, Eigen::Dynamic, 3> t =
        P.middleCols<3>(kTheta) * A_tt.transpose() - dt * P.middleCols<3>(kBg);
    P.middleCols<3>(kTheta) += t;
  }
  // Noise. White accelerometer/gyro noise: psd^2 dt (isotropic, so G = R_wb drops out). Random
  // walks of the biases and the time offset as published: psd^2 / dt per IMU sample, shared out
  // over the parts of a sample interval split at a clone.
  const double share = dt_sample > 0.0 ? dt / dt_sample : 1.0;
  const double sa = options_.noise_psd_a, sw = options_.noise_psd_w_deg * kRadPerDeg;
  const double sba = options_.noise_psd_b_a, sbw = options_.noise_psd_b_w_deg * kRadPerDeg;
  P.block<3, 3>(kV, kV).diagonal().array() += sa * sa * dt;
  P.block<3, 3>(kTheta, kTheta).diagonal().array() += sw * sw * dt;
  P.block<3, 3>(kBa, kBa).diagonal().array() += sba * sba / dt_sample * share;
  P.block<3, 3>(kBg, kBg).diagonal().array() += sbw * sbw / dt_sample * share;
  P(kBalt, kBalt) += options_.noise_psd_b_alt * options_.noise_psd_b_alt / dt_sample * share;
  if (options_.estimate_time_offset && !is_static_) {
    const double std_td = options_.noise_psd_t_d;
    for (int i = 0; i < static_cast<int>(radars_.size()); ++i) {
      const int k = radarIndex(i) + 6;
      P(k, k) += std_td * std_td / dt_sample * share;
    }
  }
}

// ---- radar -------------------------------------------------------------------------------------

void EkfRio::addRadarScan(const RadarScan& scan) {
  if (scan.radar_id < 0 || scan.radar_id >= static_cast<int>(rig_.radars.size()))
    throw std::invalid_argument("ekf-rio: scan at t=" + formatTime(scan.t) + " has radar_id " +
                                std::to_string(scan.radar_id) + " but the rig has " +
                                std::to_string(rig_.radars.size()) + " radars");
  stats_.count("radar/scans");
  stats_.count("radar/points", static_cast<std::int64_t>(scan.points.size()));
  if (!initialized_) {
    // Before initialisation the radar only votes on standstill.
    RioRadarVelocity est;
    {
      ScopedTimer timer(stats_, "ego_velocity");
      est = frontends_[static_cast<std::size_t>(scan.radar_id)].estimate(scan, &stats_);
    }
    standstill_.addRadar(scan.t, radarVerdict(est, scan.radar_id, scan.t));
    stats_.count("radar/before_init");
    return;
  }
  const RadarState& radar = radars_[static_cast<std::size_t>(scan.radar_id)];
  PendingScan s;
  s.scan = scan;
  const double half_frame = 0.5e-3 * options_.radar_frame_ms;
  // A diverged filter must not turn its time offset into an overflow or an ever-growing queue.
  const double t_d = std::isfinite(radar.t_d) ? std::clamp(radar.t_d, -0.2, 0.2) : 0.0;
  if (t_d != radar.t_d) stats_.count("radar/time_offset_clamped");
  s.t_clone = scan.t + fromSeconds(half_frame + t_d);
  s.t_update = s.t_clone + fromSeconds(half_frame);
  auto it = std::upper_bound(pending_.begin(), pending_.end(), s.t_clone,
                             [](Timestamp t, const PendingScan& p) { return t < p.t_clone; });
  pending_.insert(it, std::move(s));
}

void EkfRio::takeClone(PendingScan& s, const Eigen::Vector3d& f, const Eigen::Vector3d& w) {
  // Stochastic cloning: x_c = (p, v, theta, b_g) of now, P <- J P J^T with J = [I; selection].
  const int n = static_cast<int>(P_.rows());
  const int sel[4] = {kP, kV, kTheta, kBg};
  P_.conservativeResize(n + kClone, n + kClone);
  for (int a = 0; a < 4; ++a) {
    P_.block(n + 3 * a, 0, 3, n) = P_.block(sel[a], 0, 3, n);
    P_.block(0, n + 3 * a, n, 3) = P_.block(0, sel[a], n, 3);
  }
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) P_.block<3, 3>(n + 3 * a, n + 3 * b) = P_.block<3, 3>(sel[a], sel[b]);
  s.cloned = true;
  s.clone_index = n;
  s.clone = {q_wb_, p_w_, v_w_, b_g_};
  s.accel_b = f;
  s.static_at_clone = is_static_ || isStaticImu(f, w);
  stats_.count("ekf_rio/clones");
}

void EkfRio::removeClone(int index) {
  // Marginalise: drop the clone's rows and columns.
  const int n = static_cast<int>(P_.rows());
  const int tail = n - index - kClone;
  if (tail > 0) {
    P_.block(index, 0, tail, n) = P_.block(index + kClone, 0, tail, n).eval();
    P_.block(0, index, n, tail) = P_.block(0, index + kClone, n, tail).eval();
  }
  P_.conservativeResize(n - kClone, n - kClone);
  for (PendingScan& p : pending_)
    if (p.cloned && p.clone_index > index) p.clone_index -= kClone;
}

void EkfRio::processScan(PendingScan& s) {
  ScopedTimer timer(stats_, "radar_update");
  const int id = s.scan.radar_id;
  RioRadarVelocity est;
  {
    ScopedTimer t2(stats_, "ego_velocity");
    const RadarState& r = radars_[static_cast<std::size_t>(id)];
    est = frontends_[static_cast<std::size_t>(id)].estimate(s.scan, &stats_,
                                                            s.clone.q_wb.toRotationMatrix() * r.T_br.R());
  }
  stats_.count(std::string("ego_velocity/") + toString(est.status));
  standstill_.addRadar(s.scan.t, radarVerdict(est, id, s.scan.t));
  const RadarState& radar = radars_[static_cast<std::size_t>(id)];
  RioRadarInputs in;
  in.gyro_mean_b = s.gyro_count > 0 ? Eigen::Vector3d(s.gyro_sum / s.gyro_count)
                                    : (last_imu_ ? last_imu_->gyro_b : Eigen::Vector3d::Zero());
  in.accel_b = s.accel_b;
  in.gravity_w = g_w_;
  in.use_omega = options_.use_w;
  if (est.ok()) {
    const Eigen::Vector3d predicted = predictRadarVelocity(s.clone, radar.T_br, in, s.clone_lag_s);
    const RioRadarJacobian J = radarVelocityJacobian(s.clone, radar.T_br, in);
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, P_.rows());
    const int c = s.clone_index, r = radarIndex(id);
    H.block<3, 3>(0, c + 0) = J.d_p;
    H.block<3, 3>(0, c + 3) = J.d_v;
    H.block<3, 3>(0, c + 6) = J.d_theta;
    H.block<3, 3>(0, c + 9) = J.d_bg;
    H.block<3, 3>(0, r + 0) = J.d_l;
    H.block<3, 3>(0, r + 3) = J.d_phi;
    if (options_.estimate_time_offset && !s.static_at_clone) H.block<3, 1>(0, r + 6) = J.d_td;
    if (s.static_at_clone) stats_.count("ekf_rio/time_offset_frozen");
    // x_rio: "adaptive threshold, very low on ZUPTs" (|v_r| <= 0.05 m/s).
    const double gate = est.v_r.norm() > 0.05 ? gate_chi2_ : gate_chi2_slow_;
    const RioCloneState clone_before = s.clone;
    in_update_ = &s;
    const bool accepted = update<3>(est.v_r - predicted, H, est.cov, gate);
    stats_.count(accepted ? "ekf_rio/radar_updates" : "ekf_rio/radar_gated");
    if (yaw_aid_) updateYaw(s, est, clone_before);
    in_update_ = nullptr;
  }
  removeClone(s.clone_index);

  // Output: the state after the update, with this scan's velocity in the body frame.
  const RadarState& rs = radars_[static_cast<std::size_t>(id)];
  const Eigen::Matrix3d R_br = rs.T_br.R();
  const Eigen::Vector3d omega = in.gyro_mean_b - b_g_;
  EgoVelocityResult ego;
  switch (est.status) {
    case RioRadarVelocity::Status::kOk:
      ego.status = EgoVelocityResult::Status::kOk;
      break;
    case RioRadarVelocity::Status::kZeroVelocity:
      ego.status = EgoVelocityResult::Status::kStatic;
      break;
    case RioRadarVelocity::Status::kTooFewPoints:
      ego.status = EgoVelocityResult::Status::kTooFewPoints;
      break;
    case RioRadarVelocity::Status::kFailed:
      ego.status = EgoVelocityResult::Status::kDegenerate;
      break;
  }
  ego.v_b = R_br * est.v_r - (options_.use_w ? omega.cross(rs.T_br.p) : Eigen::Vector3d::Zero());
  ego.cov = R_br * est.cov * R_br.transpose();
  ego.n_points = est.n_valid;
  ego.n_inliers = static_cast<int>(est.inliers_r.size());
  ego.inliers_b.reserve(est.inliers_r.size());
  for (const Eigen::Vector3f& p : est.inliers_r)
    ego.inliers_b.push_back((rs.T_br * p.cast<double>()).cast<float>());
  NavState state = currentState();
  emitSlotOutput(std::move(state), std::move(ego));
}

void EkfRio::updateYaw(PendingScan& s, const RioRadarVelocity& est, const RioCloneState& clone_before) {
  // As x_rio: the measurement from the clone as it was before the velocity update, the residual
  // against the clone after it.
  std::vector<ManhattanYawAid::Detection> detections;
  detections.reserve(est.inliers_r.size());
  for (std::size_t k = 0; k < est.inliers_r.size(); ++k)
    detections.push_back({est.inliers_r[k].cast<double>(), est.inliers_intensity[k]});
  std::vector<Eigen::Matrix3d> R_br;
  R_br.reserve(radars_.size());
  for (const RadarState& r : radars_) R_br.push_back(r.T_br.R());
  const bool was_initialized = yaw_aid_->initialized();
  const std::optional<double> yaw_m = yaw_aid_->measure(
      s.scan.radar_id, detections, clone_before.q_wb.toRotationMatrix(), clone_before.v_w, R_br);
  if (!was_initialized && yaw_aid_->initialized()) {
    std::ostringstream note;
    note << "yaw aid: Manhattan angle " << yaw_aid_->manhattanAngle() / kRadPerDeg
         << " deg found at t=" << formatTime(s.scan.t) << " after " << yaw_aid_->initScans() << " scans";
    notes_.push_back(note.str());
  }
  if (!yaw_m) return;
  const Eigen::Matrix3d R_clone = s.clone.q_wb.toRotationMatrix();
  const double r = std::remainder(*yaw_m - yawOf(R_clone), 2.0 * M_PI);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(1, P_.rows());
  H.block<1, 3>(0, s.clone_index + 6) = yawJacobian(R_clone);
  const double sigma = options_.yaw_aiding.sigma_yaw_deg * kRadPerDeg;
  const bool accepted = update<1>(Eigen::Matrix<double, 1, 1>(r), H,
                                  Eigen::Matrix<double, 1, 1>(sigma * sigma), yaw_gate_chi2_);
  stats_.count(accepted ? "ekf_rio/yaw_updates" : "ekf_rio/yaw_gated");
}

template <int Dim>
bool EkfRio::update(const Eigen::Matrix<double, Dim, 1>& r, const Eigen::MatrixXd& H,
                    const Eigen::Matrix<double, Dim, Dim>& R, double gate_chi2) {
  // H is zero outside a few columns (the clone's and the radar's, or position and b_alt): P H^T
  // from those alone.
  std::vector<int> cols;
  for (int j = 0; j < static_cast<int>(H.cols()); ++j)
    if (H.col(j).squaredNorm() > 0.0) cols.push_back(j);
  Eigen::MatrixXd PHt = Eigen::MatrixXd::Zero(P_.rows(), Dim);  // n x Dim
  for (int j : cols) PHt.noalias() += P_.col(j) * H.col(j).transpose();
  Eigen::Matrix<double, Dim, Dim> S = R;
  for (int j : cols) S.noalias() += H.col(j) * PHt.row(j);
  const Eigen::LLT<Eigen::Matrix<double, Dim, Dim>> llt(S);
  if (llt.info() != Eigen::Success) {
    stats_.count("ekf_rio/update_singular");
    return false;
  }
  if (gate_chi2 > 0.0 && r.dot(llt.solve(r)) >= gate_chi2) return false;
  const Eigen::MatrixXd K = llt.solve(PHt.transpose()).transpose();  // n x Dim
  // Joseph form (I - K H) P (I - K H)^T + K R K^T, expanded (exact for any gain, O(n^2)):
  // P + K S K^T - K (P H^T)^T - (P H^T) K^T = P + K M^T + M K^T with M = K S / 2 - P H^T.
  const Eigen::MatrixXd M = 0.5 * K * S - PHt;
  P_.noalias() += K * M.transpose();
  P_.noalias() += M * K.transpose();
  correct(K * r);
  return true;
}

void EkfRio::correct(const Eigen::VectorXd& dx) {
  p_w_ += dx.segment<3>(kP);
  v_w_ += dx.segment<3>(kV);
  q_wb_ = (q_wb_ * expQuat(dx.segment<3>(kTheta))).normalized();
  b_a_ += dx.segment<3>(kBa);
  b_g_ += dx.segment<3>(kBg);
  b_alt_ += dx(kBalt);
  for (int i = 0; i < static_cast<int>(radars_.size()); ++i) {
    const int r = radarIndex(i);
    RadarState& rs = radars_[static_cast<std::size_t>(i)];
    rs.T_br.p += dx.segment<3>(r);
    rs.T_br.q = (rs.T_br.q * expQuat(dx.segment<3>(r + 3))).normalized();
    rs.t_d += dx(r + 6);
  }
  const auto correctClone = [&](PendingScan& s) {
    const int c = s.clone_index;
    s.clone.p_w += dx.segment<3>(c);
    s.clone.v_w += dx.segment<3>(c + 3);
    s.clone.q_wb = (s.clone.q_wb * expQuat(dx.segment<3>(c + 6))).normalized();
    s.clone.b_g += dx.segment<3>(c + 9);
  };
  for (PendingScan& s : pending_)
    if (s.cloned) correctClone(s);
  if (in_update_) correctClone(*in_update_);
}

// ---- barometer ---------------------------------------------------------------------------------

void EkfRio::addPressure(const PressureSample& p) {
  stats_.count("baro/samples");
  if (!options_.altimeter_update) return;
  if (!(std::isfinite(p.pressure_pa) && p.pressure_pa > 0.0)) {
    stats_.count("baro/invalid_dropped");
    return;
  }
  if (!initialized_) {
    // Kept for the offset: the readings of the initial period (at most init_duration_s long).
    baro_init_.push_back(p);
    const Timestamp keep = fromSeconds(options_.init_duration_s + 1.0);
    while (baro_init_.front().t < p.t - keep) baro_init_.pop_front();
    return;
  }
  baro_pending_.push_back(p);
  if (baro_pending_.size() > kMaxPendingPressure) {
    // No IMU for a long while: the oldest readings go (the filter cannot reach them in time).
    baro_pending_.pop_front();
    stats_.count("baro/dropped_no_imu");
  }
  applyPressure();
}

void EkfRio::setBaroReference(Timestamp t_init) {
  // As the published filter: the offset is the mean negative height of the readings before
  // initialisation (here those of the averaged initial period), so the odometry origin is at
  // height 0. Readings after the initial time wait for the filter to reach them.
  double sum = 0.0;
  int n = 0;
  for (const PressureSample& p : baro_init_) {
    if (p.t > t_init) {
      baro_pending_.push_back(p);
    } else if (p.t >= init_since_) {
      sum += baroNegativeHeight(p.pressure_pa);
      ++n;
    }
  }
  baro_init_.clear();
  if (n == 0) return;  // the first reading after initialisation sets it
  b_alt_ = sum / n + options_.b_0_alt;
  baro_referenced_ = true;
  stats_.count("baro/reference_samples", n);
  std::ostringstream note;
  note << "barometer: offset b_alt " << b_alt_ << " m from the mean of " << n
       << " pressure readings over the initial period";
  notes_.push_back(note.str());
}

void EkfRio::applyPressure() {
  while (!baro_pending_.empty() && baro_pending_.front().t <= t_filter_) {
    const PressureSample p = baro_pending_.front();
    baro_pending_.pop_front();
    updateBaro(p);
  }
}

void EkfRio::updateBaro(const PressureSample& p) {
  const double z = baroNegativeHeight(p.pressure_pa);
  if (!baro_referenced_) {
    // [M] No reading in the initial period (the published filter starts b_alt at 0 then): the
    // first one sets the reference at the current height and is not used as a measurement.
    b_alt_ = z + p_w_.z() + options_.b_0_alt;
    baro_referenced_ = true;
    std::ostringstream note;
    note << "barometer: no pressure reading in the initial period; offset b_alt " << b_alt_
         << " m from the first reading, at t=" << formatTime(p.t);
    notes_.push_back(note.str());
    return;
  }
  ScopedTimer timer(stats_, "baro_update");
  // The published update at the current filter time (the first IMU sample at or after the
  // reading), sigma_altimeter as the noise, no gate.
  const RioBaroJacobian J = baroJacobian(p_w_, b_alt_);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(1, P_.rows());
  H.block<1, 3>(0, kP) = J.d_p;
  H(0, kBalt) = J.d_b_alt;
  const Eigen::Matrix<double, 1, 1> r(z - predictBaroNegativeHeight(p_w_, b_alt_));
  const Eigen::Matrix<double, 1, 1> R(options_.sigma_altimeter * options_.sigma_altimeter);
  if (update<1>(r, H, R, 0.0)) stats_.count("ekf_rio/baro_updates");
}

void EkfRio::finish() {
  // Readings after the last IMU sample cannot be reached.
  if (!baro_pending_.empty())
    stats_.count("baro/dropped_at_end", static_cast<std::int64_t>(baro_pending_.size()));
  baro_pending_.clear();
  if (options_.altimeter_update && stats_.counter("baro/samples") == 0)
    notes_.push_back("barometer: no pressure readings (input.pressure_topic), so no altimeter update");
  // Frames already cloned are updated with the gyro samples they have; the others are dropped.
  while (!pending_.empty()) {
    PendingScan s = std::move(pending_.front());
    pending_.erase(pending_.begin());
    if (s.cloned) {
      processScan(s);
    } else {
      stats_.count("ekf_rio/dropped_at_end");
    }
  }
  if (const std::int64_t n = stats_.counter("ekf_rio/scans_without_intensity"); n > 0)
    notes_.push_back(std::to_string(n) +
                     " radar scans carried no intensity field: the min_db gate was not applied to them");
  if (initialized_ && stats_.counter("ekf_rio/radar_updates") == 0)
    notes_.push_back(
        "warning: no radar update was taken in the whole run; the filter ran on the IMU alone "
        "(see reject/ekf_rio_gates and ekf_rio/radar_gated in the stats)");
  if (yaw_aid_ && initialized_ && !yaw_aid_->initialized())
    notes_.push_back("yaw aid: no Manhattan angle found (" + std::to_string(yaw_aid_->initScans()) +
                     " scans of close horizontal detections at speed; it needs more than " +
                     std::to_string(options_.yaw_aiding.n_init) + " and a histogram peak above " +
                     std::to_string(options_.yaw_aiding.min_n_peak) + ")");
  if (options_.estimate_extrinsics && initialized_) {
    // The online calibration's result against the rig's extrinsic: what a user would copy back.
    for (std::size_t i = 0; i < radars_.size(); ++i) {
      const Pose3& prior = rig_.radars[i].T_br;
      const Pose3& est = radars_[i].T_br;
      // Body-frame rotation taking the configured radar frame to the estimated one: R_est = dR R_prior.
      const Eigen::Matrix3d dR = est.R() * prior.R().transpose();
      const int r = radarIndex(static_cast<int>(i));
      std::ostringstream note;
      note.precision(3);
      note << std::fixed << "extrinsic of radar " << rig_.radars[i].name
           << " after online calibration: translation change [" << (est.p - prior.p).transpose()
           << "] m, rotation change roll/pitch/yaw about the body axes [" << rollOf(dR) / kRadPerDeg << ", "
           << pitchOf(dR) / kRadPerDeg << ", " << yawOf(dR) / kRadPerDeg
           << "] deg (filter sigma of the rotation state ["
           << (P_.block<3, 3>(r + 3, r + 3).diagonal().cwiseSqrt() / kRadPerDeg).transpose() << "] deg)";
      notes_.push_back(note.str());
    }
  }
  if (options_.estimate_time_offset && initialized_) {
    for (std::size_t i = 0; i < radars_.size(); ++i) {
      std::ostringstream note;
      note << "time offset of radar " << rig_.radars[i].name << ": " << radars_[i].t_d * 1e3 << " ms (sigma "
           << std::sqrt(P_(radarIndex(static_cast<int>(i)) + 6, radarIndex(static_cast<int>(i)) + 6)) * 1e3
           << " ms)";
      notes_.push_back(note.str());
    }
  }
}

NavState EkfRio::currentState() const {
  NavState s;
  s.t = t_filter_;
  s.q_wb = q_wb_;
  s.p_wb = p_w_;
  s.v_w = v_w_;
  s.v_b = q_wb_.conjugate() * v_w_;
  s.gyro_bias = b_g_;
  s.accel_bias = b_a_;
  if (P_.rows() >= kNav) s.accel_bias_var = P_.block<3, 3>(kBa, kBa).diagonal();
  s.is_static = is_static_;
  if (last_imu_) {
    s.omega_b = last_imu_->gyro_b - b_g_;
    s.accel_corrected_b = last_imu_->accel_b - b_a_ + q_wb_.conjugate() * g_w_;
  }
  return s;
}

}  // namespace mrio
