#include "mrio/estimators/window/mrio_window.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/core/time.h"
#include "mrio/estimators/common/doppler_bins.h"

namespace mrio {
namespace {

/// The fixed-lag smoother's options. Under mrio-batch its states only initialise the batch, so
/// they are handed out as solved: the output blend would shift the guesses by its offset, and a lag
/// would only keep them longer.
WindowOptions fixedLagOptions(const WindowOptions& options) {
  WindowOptions o = options;
  if (o.batch) {
    o.output_blend_s = 0.0;
    o.output_lag_s = 0.0;
  }
  return o;
}

}  // namespace

MrioWindow::MrioWindow(const WindowOptions& options, const Rig& rig)
    : rig_(rig),
      front_(validatedOptions(options, "mrio-window options").front_end, rig),
      imu_frontend_(rig.T_bi),
      window_options_(options),
      window_(fixedLagOptions(options), rig),
      known_bin_(rig.radars.size(), 0.0),
      zero_seen_(rig.radars.size(), 0) {
  front_.setRecordSlots(true);
  batch_ = options.batch;
  batch_options_ = options;
  batch_options_.max_iterations = options.batch_max_iterations;
  batch_options_.max_solve_time_s = options.batch_max_solve_time_s;
  batch_options_.linear_solver = "sparse_normal_cholesky";
  if (batch_options_.sparse_library == "auto") batch_options_.sparse_library = "suite_sparse";
}

void MrioWindow::addImu(const ImuSample& raw) {
  const BodyImu imu = imu_frontend_.toBody(raw);
  front_.addImu(raw);
  if (!last_imu_ || imu.t > last_imu_->t) {
    last_imu_ = imu;
    imu_since_slot_.push_back(imu);
    // Before the first slot only the latest samples can be a slot's own (a front end that never
    // initialises must not make this grow for the whole run).
    if (window_.empty() && imu_since_slot_.size() > 8) imu_since_slot_.erase(imu_since_slot_.begin());
  }
  collectFrontEnd();
}

void MrioWindow::addRadarScan(const RadarScan& scan) {
  front_.addRadarScan(scan);
  collectFrontEnd();
}

void MrioWindow::finish() {
  front_.finish();
  collectFrontEnd();
  emitSmoothed(window_.flush());
  if (batch_) solveBatch();
}

void MrioWindow::solveBatch() {
  if (batch_slots_.empty()) return;
  ScopedTimer timer(stats_, "batch_solve");
  const auto t0 = std::chrono::steady_clock::now();
  SlidingWindow all(batch_options_, rig_);
  std::size_t k = 0;
  for (BatchSlot& s : batch_slots_) {
    // The fixed-lag smoother's estimate of the slot is the guess (both lists are in time order).
    while (k < fixed_lag_states_.size() && fixed_lag_states_[k].t < s.input.t) ++k;
    if (k < fixed_lag_states_.size() && fixed_lag_states_[k].t == s.input.t) {
      const NavState& f = fixed_lag_states_[k];
      s.input.guess.q_wb = f.q_wb;
      s.input.guess.p_wb = f.p_wb;
      s.input.guess.v_w = f.v_w;
      s.input.guess.accel_bias = f.accel_bias;
      s.input.guess.gyro_bias = f.gyro_bias;
    }
    all.addSlot(std::move(s.input), s.imu);
  }
  batch_slots_.clear();
  all.solve();  // robust weights of the compressed Doppler rows refreshed once before the last solve
  for (SmoothedSlot& s : all.flush()) outputs_.push_back(std::move(s.output));
  batch_solve_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  stats_.merge(all.stats(), "batch/");
}

void MrioWindow::collectFrontEnd() {
  std::vector<MrioEkf::SlotRecord> records = front_.takeSlotRecords();
  std::vector<EstimatorOutput> outputs = front_.takeOutputs();
  std::size_t r = 0;
  for (EstimatorOutput& out : outputs) {
    const Timestamp t = out.state.t;
    // Slots the front end closed before it was initialised have no output.
    while (r < records.size() && records[r].t < t) ++r;
    if (r < records.size() && records[r].t == t && last_imu_) {
      const MrioEkf::SlotRecord& rec = records[r++];
      SlotInput in;
      in.t = t;
      in.guess = initialGuess(out.state);
      in.is_static = out.state.is_static;
      in.terms = rec.terms;
      in.realtime = out;
      in.realtime.smoothed = false;
      // The front end refers a slot to the IMU sample it had propagated to: the latest one, or the
      // one before when the slot closed on an IMU sample's arrival.
      const auto at_slot = std::find_if(imu_since_slot_.rbegin(), imu_since_slot_.rend(),
                                        [&](const BodyImu& s) { return s.t == t; });
      if (at_slot == imu_since_slot_.rend()) {
        stats_.count("window/slot_time_mismatch");
        outputs_.push_back(std::move(out));
        continue;
      }
      in.imu = *at_slot;
      if (in.imu.has_orientation && front_.ahrsTrusted()) in.ahrs_q_wb = in.imu.q_wb;
      for (std::size_t k = 0; k < rec.scans.size(); ++k) {
        const RadarScan& scan = rec.scans[k];
        const RadarExtrinsic& radar = rig_.radars[static_cast<std::size_t>(scan.radar_id)];
        WindowScan ws;
        ws.radar_id = scan.radar_id;
        ws.omega_m_b = rec.omega_b[k] + rec.gyro_bias;
        ws.velocity_offset_b = rec.velocity_offset_b[k];
        const Eigen::Matrix3d R_br = radar.T_br.R();
        double& bin = known_bin_[static_cast<std::size_t>(scan.radar_id)];
        bin = detectDopplerBin(scan.points, bin);
        const std::vector<RadarPoint> points =
            filterPoints(radar, scan.points, &filter_stats_, scan.has_intensity);
        const bool zero_removed = zeroBinRemoved(window_options_.front_end.ego_velocity.zero_bin, bin, points,
                                                 &zero_seen_[static_cast<std::size_t>(scan.radar_id)]);
        for (const RadarPoint& p : points) {
          const double range = p.p_r.norm();
          if (!(range > 0.0)) continue;
          const Eigen::Vector3d d = p.p_r / range;  // radar frame, x boresight
          const double az = std::atan2(d.y(), d.x()), el = std::asin(std::clamp(d.z(), -1.0, 1.0));
          DopplerScanFactor::Point pt{R_br * d, p.doppler};
          pt.t_az_b = R_br * Eigen::Vector3d(-std::sin(az), std::cos(az), 0.0);
          pt.t_el_b = R_br * Eigen::Vector3d(-std::sin(el) * std::cos(az), -std::sin(el) * std::sin(az),
                                             std::cos(el));
          pt.bin = bin;
          pt.zero_bin_removed = zero_removed;
          ws.points.push_back(pt);
        }
        in.scans.push_back(std::move(ws));
      }
      const NavState front_state = out.state;
      if (batch_) batch_slots_.push_back({in, imu_since_slot_});
      {
        ScopedTimer timer(stats_, "window_add_slot");
        window_.addSlot(std::move(in), imu_since_slot_);
      }
      // Samples after the slot's time belong to the next one.
      imu_since_slot_.erase(imu_since_slot_.begin(), at_slot.base());
      last_front_end_slot_ = front_state;
      emitSmoothed(window_.update());
    }
    outputs_.push_back(std::move(out));  // real time, as the front end produced it
  }
}

NavState MrioWindow::initialGuess(const NavState& fe) const {
  if (window_.empty() || !last_front_end_slot_) return fe;
  // The front end's motion since the previous slot, applied to the window's estimate of it.
  const NavState w = window_.newest();
  const NavState& f0 = *last_front_end_slot_;
  NavState g = fe;
  const Eigen::Quaterniond dq = f0.q_wb.conjugate() * fe.q_wb;
  g.q_wb = (w.q_wb * dq).normalized();
  g.p_wb = w.p_wb + w.q_wb * (f0.q_wb.conjugate() * (fe.p_wb - f0.p_wb));
  g.v_w = g.q_wb * fe.v_b;
  g.accel_bias = w.accel_bias;
  g.gyro_bias = w.gyro_bias;
  return g;
}

void MrioWindow::emitSmoothed(std::vector<SmoothedSlot>&& slots) {
  for (SmoothedSlot& s : slots) {
    if (batch_) {
      fixed_lag_states_.push_back(s.output.state);  // guesses for the batch; the batch is the output
    } else {
      outputs_.push_back(std::move(s.output));
    }
  }
}

const RunStats& MrioWindow::stats() const {
  merged_stats_ = stats_;
  merged_stats_.merge(front_.stats());  // its keys (radar_slot, stage1/...) stay as mrio-ekf names them
  merged_stats_.merge(window_.stats());
  return merged_stats_;
}

std::vector<std::string> MrioWindow::notes() const {
  std::vector<std::string> notes = front_.notes();
  std::vector<double> t = window_.solveTimes();
  if (!t.empty()) {
    std::sort(t.begin(), t.end());
    char buf[320];
    // How many solves stopped at the iteration or time cap before Ceres' convergence tests: a
    // capped smoother's answer depends on its budget, so the user should see it.
    std::snprintf(buf, sizeof buf,
                  "window: %zu solves, median %.2f ms, p90 %.2f ms, max %.2f ms; %lld stopped at the cap "
                  "(max_iterations %d, max_solve_time_s %g) before converging",
                  t.size(), 1e3 * t[t.size() / 2], 1e3 * t[std::min(t.size() - 1, t.size() * 9 / 10)],
                  1e3 * t.back(), static_cast<long long>(window_.stats().counter("window/solves_capped")),
                  window_options_.max_iterations, window_options_.max_solve_time_s);
    notes.emplace_back(buf);
  }
  if (const std::vector<Timestamp>& re = window_.reanchorTimes(); !re.empty()) {
    std::string times;
    for (std::size_t i = 0; i < re.size() && i < 5; ++i) times += (i ? ", " : "") + formatTime(re[i]);
    if (re.size() > 5) times += ", ...";
    char buf[640];
    std::snprintf(
        buf, sizeof buf,
        "window: position re-anchored %zu times (at t=%s): the drive since the last anchor had left "
        "the position relative to it less certain than reanchor_position_sigma %g m (or than the "
        "prior's eigenvalue floor carries), so the position is held at the oldest slot instead; "
        "heading and biases keep their information. Long drives without a standstill: stop more often",
        re.size(), times.c_str(), window_options_.reanchor_position_sigma);
    notes.emplace_back(buf);
  }
  if (window_.calibratesRadars()) {
    // The online calibration's result against the rig's extrinsic: what a user would copy back.
    for (std::size_t r = 0; r < rig_.radars.size(); ++r) {
      const Eigen::Matrix3d dR = expSO3(window_.radarRotation(r));
      const Eigen::Vector3d sigma = window_.radarRotationSigma(r) / kRadPerDeg;
      char buf[400];
      std::snprintf(buf, sizeof buf,
                    "window: rotation of radar %s after online calibration (body frame, R_br = dR "
                    "R_br,configured): roll/pitch/yaw [%.3f, %.3f, %.3f] deg, sigma [%.3f, %.3f, %.3f] deg",
                    rig_.radars[r].name.c_str(), rollOf(dR) / kRadPerDeg, pitchOf(dR) / kRadPerDeg,
                    yawOf(dR) / kRadPerDeg, sigma.x(), sigma.y(), sigma.z());
      notes.emplace_back(buf);
    }
  }
  if (batch_solve_s_) {
    char buf[120];
    std::snprintf(buf, sizeof buf, "batch: every slot in one problem after the run, %.2f s", *batch_solve_s_);
    notes.emplace_back(buf);
  }
  return notes;
}

}  // namespace mrio
