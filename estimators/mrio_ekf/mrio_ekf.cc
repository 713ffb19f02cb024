#include "mrio/estimators/mrio_ekf/mrio_ekf.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio {

bool MrioEkf::StopCounter::add(Timestamp t) {
  // Updates of one stop come every slot; a stop needs several seconds of driving to end and the next
  // to settle, so updates further apart than this belong to separate stops.
  constexpr double kSeparateStopsS = 2.5;
  const bool starts = count == 0 || toSeconds(t - last_t) > kSeparateStopsS;
  if (starts) ++count;
  last_t = t;
  return starts;
}

void visitOptions(OptionsVisitor& v, EgoVelocityOptions& o) {
  std::string method = toString(o.method);
  v.choice("method", method, {"least_squares", "total_least_squares", "ransac", "errors_in_variables"});
  o.method = egoVelocityMethodFromString(method);
  v.field("min_points", o.min_points);
  v.field("max_condition", o.max_condition);
  v.field("doppler_sigma", o.doppler_sigma);
  v.field("direction_sigma", o.direction_sigma);
  v.field("velocity_sigma_offset", o.velocity_sigma_offset);
  v.field("azimuth_sigma", o.azimuth_sigma);
  v.field("elevation_sigma", o.elevation_sigma);
  v.field("outlier_sigmas", o.outlier_sigmas);
  v.field("outlier_min_abs", o.outlier_min_abs);
  v.field("outlier_iterations", o.outlier_iterations);
  v.field("zero_doppler_abs", o.zero_doppler_abs);
  v.field("zero_fraction", o.zero_fraction);
  v.field("zero_min_points", o.zero_min_points);
  v.field("doppler_quantization", o.doppler_quantization);
  v.field("doppler_bin_sigma", o.doppler_bin_sigma);
  v.field("quantization_iterations", o.quantization_iterations);
  v.choice("zero_bin", o.zero_bin, {"auto", "removed", "kept"});
  v.field("residual_test_z", o.residual_test_z);
  v.field("ransac_inlier_threshold", o.ransac_inlier_threshold);
  v.field("ransac_outlier_probability", o.ransac_outlier_probability);
  v.field("ransac_success_probability", o.ransac_success_probability);
  int seed = static_cast<int>(o.ransac_seed);
  v.field("ransac_seed", seed);
  o.ransac_seed = static_cast<std::uint32_t>(seed);
}

void visitOptions(OptionsVisitor& v, MrioEkfOptions& o) {
  v.section("ego_velocity", [&](OptionsVisitor& s) { visitOptions(s, o.ego_velocity); });
  v.section("stage1", [&](OptionsVisitor& s) { visitOptions(s, o.stage1); });
  v.section("stage2", [&](OptionsVisitor& s) { visitOptions(s, o.stage2); });
  v.section("standstill", [&](OptionsVisitor& s) { visitOptions(s, o.standstill); });
  v.section("baro", [&](OptionsVisitor& s) { visitOptions(s, o.baro); });
  v.section("nonholonomic", [&](OptionsVisitor& s) { visitOptions(s, o.nonholonomic); });
  v.field("slot_window_s", o.slot_window_s);
  v.choice("heading_source", o.heading_source, {"gyro", "ahrs"});
  v.field("ahrs_tilt_sigma", o.ahrs_tilt_sigma);
  v.field("standstill_rate_settle_s", o.standstill_rate_settle_s);
  v.field("standstill_rate_lookahead_s", o.standstill_rate_lookahead_s);
  v.field("zero_rate_sigma_min", o.zero_rate_sigma_min);
  v.field("silent_radar_min_radars", o.silent_radar_min_radars);
  v.field("dynamic_init_gyro_bias_sigma", o.dynamic_init_gyro_bias_sigma);
  v.field("radar_moving_max_sigma", o.radar_moving_max_sigma);
  v.field("ahrs_max_tilt_error_deg", o.ahrs_max_tilt_error_deg);
  v.field("missing_scans_after_periods", o.missing_scans_after_periods);
  v.field("max_imu_gap_s", o.max_imu_gap_s);
  v.field("output_imu_rate", o.output_imu_rate);
}

std::string MrioEkfOptions::validate() const {
  for (const std::string& e : {ego_velocity.validate(), stage1.validate(), stage2.validate(),
                               standstill.validate(), baro.validate(), nonholonomic.validate()})
    if (!e.empty()) return e;
  if (!(slot_window_s >= 0.0 && slot_window_s <= 0.2)) return "slot_window_s must be in [0, 0.2] s";
  if (heading_source != "gyro" && heading_source != "ahrs") return "heading_source must be gyro or ahrs";
  if (!(dynamic_init_gyro_bias_sigma > 0.0)) return "dynamic_init_gyro_bias_sigma must be > 0";
  if (!(radar_moving_max_sigma > 0.0)) return "radar_moving_max_sigma must be > 0";
  if (!(ahrs_max_tilt_error_deg > 0.0)) return "ahrs_max_tilt_error_deg must be > 0";
  if (!(standstill_rate_settle_s >= 0.0 && standstill_rate_lookahead_s >= 0.0))
    return "standstill_rate_settle_s and standstill_rate_lookahead_s must be >= 0";
  if (silent_radar_min_radars < 0) return "silent_radar_min_radars must be >= 0";
  if (!(max_imu_gap_s > 0.0)) return "max_imu_gap_s must be > 0";
  return "";
}

MrioEkf::MrioEkf(const MrioEkfOptions& options, const Rig& rig)
    : options_(validatedOptions(options, "mrio-ekf options")),
      rig_(rig),
      imu_frontend_(rig.T_bi),
      ego_solver_(options.ego_velocity, rig),
      standstill_(options.standstill),
      stage1_(options.stage1),
      stage2_2d_(options.stage2),
      stage2_3d_(options.stage2),
      mode_3d_(options.stage2.mode == "3d"),
      nonholonomic_(options.nonholonomic),
      slots_(options.slot_window_s, static_cast<int>(rig.radars.size())),
      rate_slots_(options.standstill_rate_settle_s, options.standstill_rate_lookahead_s),
      missing_scans_(options.missing_scans_after_periods, static_cast<int>(rig.radars.size())),
      baro_(options.baro) {
  if (rig.radars.empty()) throw std::invalid_argument("mrio-ekf: the rig has no radar");
}

void MrioEkf::addImu(const ImuSample& raw) {
  BodyImu imu = imu_frontend_.toBody(raw);
  if (!ahrs_trusted_) imu.has_orientation = false;
  if (last_imu_ && imu.t <= last_imu_->t) {
    stats_.count("imu/out_of_order_dropped");
    return;
  }
  stats_.count("imu/samples");
  // Across an IMU gap nothing says the robot stood still: no empty scans stand in for it.
  if (last_imu_ && toSeconds(imu.t - last_imu_->t) > options_.max_imu_gap_s) missing_scans_.skipTo(imu.t);
  fillMissingScans(imu.t);
  standstill_.setGyroBias(stage1_.gyroBias(), initialized());
  standstill_.addImu(imu.t, imu.accel_b, imu.gyro_b);
  if (slots_.dueAt(imu.t)) processSlot();
  // Slot processing or initialisation may just have found the IMU's orientation untrustworthy.
  if (!ahrs_trusted_) imu.has_orientation = false;
  if (!initialized()) {
    tryInitialize(nullptr);
    if (!ahrs_trusted_) imu.has_orientation = false;
    last_imu_ = imu;
    if (initialized()) t_filter_ = imu.t;
    return;
  }
  {
    ScopedTimer timer(stats_, "imu_propagation");
    propagate(imu);
  }
  last_imu_ = imu;
  gyro_sum_ += imu.gyro_b;
  ++gyro_count_;
  if (options_.output_imu_rate) outputs_.push_back({currentState(), {}, false});
}

void MrioEkf::fillMissingScans(Timestamp t) {
  const std::vector<RadarScan> empty = missing_scans_.due(t);
  if (empty.empty()) return;
  const Eigen::Vector3d omega_b =
      last_imu_ ? Eigen::Vector3d(last_imu_->gyro_b - stage1_.gyroBias()) : Eigen::Vector3d::Zero();
  stats_.count("radar/missing_scans_filled", static_cast<std::int64_t>(empty.size()));
  for (const RadarScan& scan : empty) {
    if (slots_.closesBefore(scan)) processSlot();
    slots_.add(scan, stage1_.v_b(), omega_b);
    if (slots_.dueAt(scan.t)) processSlot();
  }
}

void MrioEkf::propagate(const BodyImu& imu) {
  const double dt = toSeconds(imu.t - t_filter_);
  if (!(dt > 0.0)) return;
  if (dt > options_.max_imu_gap_s) stats_.count("imu/gaps_bridged");
  imu_dt_sum_ += dt;
  ++imu_steps_;
  // Trapezoidal inputs over the step.
  const Eigen::Vector3d a = last_imu_ ? 0.5 * (imu.accel_b + last_imu_->accel_b) : imu.accel_b;
  const Eigen::Vector3d w = last_imu_ ? 0.5 * (imu.gyro_b + last_imu_->gyro_b) : imu.gyro_b;
  stage1_.propagate(a, w, dt);
  const Eigen::Vector3d a_corr = stage1_.correctedAccel(a);
  const Eigen::Vector3d w_corr = w - stage1_.gyroBias();
  const Eigen::Matrix3d R_wb = stage1_.q_wb().toRotationMatrix();
  if (mode_3d_) {
    stage2_3d_.propagate(a_corr, w_corr, R_wb, dt);
  } else {
    const Eigen::Vector3d forward_w = R_wb.col(0);
    const double roll = rollOf(R_wb), pitch = pitchOf(R_wb);
    const double yaw_rate = (std::sin(roll) * w_corr.y() + std::cos(roll) * w_corr.z()) / std::cos(pitch);
    z_2d_ += stage2_2d_.speed() * forward_w.z() * dt;
    stage2_2d_.propagate(a_corr.x(), yaw_rate, std::hypot(forward_w.x(), forward_w.y()), dt);
  }
  t_filter_ = imu.t;
}

void MrioEkf::addRadarScan(const RadarScan& scan) {
  if (scan.radar_id < 0 || scan.radar_id >= static_cast<int>(rig_.radars.size()))
    throw std::invalid_argument("mrio-ekf: scan at t=" + formatTime(scan.t) + " has radar_id " +
                                std::to_string(scan.radar_id) + " but the rig has " +
                                std::to_string(rig_.radars.size()) + " radars");
  stats_.count("radar/scans");
  stats_.count("radar/points", static_cast<std::int64_t>(scan.points.size()));
  missing_scans_.onScan(scan);
  if (slots_.closesBefore(scan)) processSlot();
  const Eigen::Vector3d omega_b =
      last_imu_ ? Eigen::Vector3d(last_imu_->gyro_b - stage1_.gyroBias()) : Eigen::Vector3d::Zero();
  slots_.add(scan, stage1_.v_b(), omega_b);
  if (slots_.dueAt(scan.t)) processSlot();
}

void MrioEkf::addPressure(const PressureSample& pressure) {
  stats_.count("baro/readings");
  if (!baro_.enabled()) return;
  if (!baro_.add(pressure)) stats_.count("baro/invalid_dropped");
}

void MrioEkf::applyBarometer() {
  const bool referenced = baro_.referenced();
  const std::optional<BaroHeight> h = baro_.take(t_filter_, mode_3d_ ? stage2_3d_.p_w().z() : z_2d_);
  if (!referenced && baro_.referenced() && !baro_.implausible())
    stage2_3d_.startBarometer(baro_.referenceSigma());
  if (!h) return;
  if (!mode_3d_) {
    stats_.count("baro/unused_in_2d");
    return;
  }
  if (!stage2_3d_.updateHeight(h->z, h->sigma * h->sigma, options_.baro.gate_chi2)) {
    stats_.count("baro/gated");
    return;
  }
  stats_.count("baro/updates");
  if (record_slots_ && !slot_records_.empty()) {
    slot_records_.back().terms.baro_z = h->z;
    slot_records_.back().terms.baro_sigma = h->sigma;
  }
}

void MrioEkf::recordBarometer() {
  if (!record_slots_ || slot_records_.empty() || !mode_3d_ || !baro_.referenced() || baro_.implausible())
    return;
  SlotRecord& rec = slot_records_.back();
  rec.terms.baro_started = true;
  rec.terms.baro_offset = stage2_3d_.baroOffset();
  rec.terms.baro_reference_sigma = baro_.referenceSigma();
}

void MrioEkf::finish() {
  if (!slots_.empty()) processSlot();
  if (stats_.counter("baro/readings") > 0) {
    std::ostringstream note;
    if (!baro_.enabled()) {
      note << "barometer: " << stats_.counter("baro/readings") << " readings, not used (baro.enabled false)";
    } else if (!mode_3d_) {
      note << "barometer: not fused with stage2.mode 2d (its height is integrated outside the filter)";
    } else if (baro_.implausible()) {
      note
          << "barometer: not fused: its readings average " << baro_.referencePressure()
          << " Pa, no surface pressure on Earth (sensor_msgs/FluidPressure is in Pa: does the driver publish "
             "hPa or kPa?)";
    } else {
      note << "barometer: " << stats_.counter("baro/updates") << " slot heights taken, "
           << stats_.counter("baro/gated") << " gated, from " << stats_.counter("baro/readings")
           << " readings; height reference from the mean of " << baro_.referenceReadings() << " readings";
      if (stats_.counter("baro/invalid_dropped") > 0)
        note << "; " << stats_.counter("baro/invalid_dropped") << " invalid readings dropped";
      if (baro_.dropped() > 0) note << "; " << baro_.dropped() << " dropped waiting for a radar slot";
    }
    notes_.push_back(note.str());
  }
  if (initialized() && mode_3d_)
    notes_.push_back(nonholonomic_.note(stats_.counter("stage2/nonholonomic_lateral"),
                                        stats_.counter("stage2/nonholonomic_vertical"),
                                        stats_.counter("stage2/nonholonomic_gated")));
  if (initialized() && !heading_note_added_) {
    if (options_.stage1.position_coupling != "off") {
      char buf[320];
      std::snprintf(buf, sizeof(buf),
                    "position coupling (stage1.position_coupling %s): Stage I's corrections moved Stage II's "
                    "position by %.3f m net over the run, by up to %.3f m at one of %d standstill%s",
                    options_.stage1.position_coupling.c_str(), handover_.total.norm(), handover_.largest_m,
                    handover_.stops.count, handover_.stops.count == 1 ? "" : "s");
      notes_.push_back(buf);
    }
    notes_.push_back(headingBudgetNote());
    heading_note_added_ = true;
  }
}

std::string MrioEkf::headingBudgetNote() const {
  // Between standstills nothing observes the yaw-rate bias (the radars' lever arms are too short),
  // so its uncertainty sets the heading drift. Users can act on it: stop longer or more often.
  const double seconds = imu_steps_ > 0 ? gyro_calibration_.samples * imu_dt_sum_ / imu_steps_ : 0.0;
  const Eigen::Vector3d up_b = stage1_.q_wb().conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Matrix3d P_bg = stage1_.covariance().block<3, 3>(BiasAwareEkf::kBg, BiasAwareEkf::kBg);
  const double filter_sigma = std::sqrt(std::max(0.0, up_b.dot(P_bg * up_b)));
  char buf[512];
  if (gyro_calibration_.information <= 0.0) {
    std::snprintf(buf, sizeof(buf),
                  "heading: no standstill gyro calibration in this run; the yaw-rate bias is known only to "
                  "%.4f deg/s (filter, 1 sigma), ~%.2f deg of heading per minute of driving. Start with "
                  "the robot standing still for a few seconds.",
                  filter_sigma * kDegPerRad, filter_sigma * kDegPerRad * 60.0);
  } else {
    const double data_sigma = 1.0 / std::sqrt(gyro_calibration_.information);
    std::snprintf(
        buf, sizeof(buf),
        "heading: gyro calibrated on %.1f s of standstill (%d stop%s); those samples bound the yaw-rate bias "
        "to %.4f deg/s (1 sigma; filter at the end: %.4f), ~%.2f deg of heading per minute of "
        "driving. Heading error shrinks as 1/sqrt(standstill time): stop longer or more often "
        "for less.",
        seconds, gyro_calibration_.stops.count, gyro_calibration_.stops.count == 1 ? "" : "s",
        data_sigma * kDegPerRad, filter_sigma * kDegPerRad, data_sigma * kDegPerRad * 60.0);
  }
  return buf;
}

void MrioEkf::applyNonHolonomic(const EgoVelocityResult& ego, double yaw_rate) {
  if (!mode_3d_) return;
  nonholonomic_.addRadar(ego.v_b, ego.cov, yaw_rate);
  const double lateral = nonholonomic_.sigma(1, yaw_rate);
  // With a barometer the height rate is its to correct: Stage II's height error comes from Stage I's
  // tilt, which v_b.z = 0 would hold against it (measured on 20 simulated runs with a barometer,
  // mrio-ekf's height RMS: Pixhawk loops 0.067 m without the constraint, 0.096 m with it on v_b.z).
  const bool baro_in_use = baro_.referenced() && !baro_.implausible();
  const double vertical = baro_in_use ? 0.0 : nonholonomic_.sigma(2, yaw_rate);
  if (!(lateral > 0.0) && !(vertical > 0.0)) return;
  const int taken = stage2_3d_.updateNonHolonomic(lateral, vertical, options_.nonholonomic.gate_chi2);
  if (taken & 1) stats_.count("stage2/nonholonomic_lateral");
  if (taken & 2) stats_.count("stage2/nonholonomic_vertical");
  if ((lateral > 0.0 && !(taken & 1)) || (vertical > 0.0 && !(taken & 2)))
    stats_.count("stage2/nonholonomic_gated");
  if (record_slots_ && !slot_records_.empty()) {
    slot_records_.back().terms.nonholonomic_lateral_sigma = (taken & 1) ? lateral : 0.0;
    slot_records_.back().terms.nonholonomic_vertical_sigma = (taken & 2) ? vertical : 0.0;
  }
}

std::optional<double> MrioEkf::silentRadarSigma(const std::vector<SlotScan>& scans,
                                                const EgoVelocityResult& ego) const {
  return silentSlotSigma(scans, ego.n_points, rig_, options_.silent_radar_min_radars,
                         options_.ego_velocity.min_points, options_.ego_velocity.zero_doppler_abs);
}

void MrioEkf::applySilentRadar(double sigma) {
  if (record_slots_ && !slot_records_.empty()) slot_records_.back().terms.silent_sigma = sigma;
  stage1_.updateZeroVelocity(sigma);
  if (mode_3d_) {
    stage2_3d_.updateBodyVelocity(Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity() * sigma * sigma,
                                  stage2_3d_.v_b());
  } else {
    stage2_2d_.updateSpeed(0.0, sigma * sigma);
  }
  stats_.count("radar/silent_slot_updates");
}

bool MrioEkf::applyPendingRates(Timestamp t) {
  bool all_taken = true;
  rate_slots_.release(t, [&](const RateSlot& r) {
    const bool taken = stage1_.updateGatedZeroRate(r.gyro_sum / r.count, r.count, r.sample_sigma);
    stats_.count(taken ? "standstill/zero_rate_updates" : "standstill/zero_rate_gated");
    if (taken) {
      const double sigma = stage1_.zeroRateSampleSigma(r.sample_sigma);
      gyro_calibration_.stops.add(t);
      gyro_calibration_.samples += r.count;
      gyro_calibration_.information += r.count / (sigma * sigma);
    }
    all_taken = all_taken && taken;
  });
  return all_taken;
}

void MrioEkf::processSlot() {
  ScopedTimer slot_timer(stats_, "radar_slot");
  const Timestamp t_slot = slots_.firstTime();
  // Every scan is referred to the current time with the filter's predicted velocity change.
  const std::vector<SlotScan> scans = slots_.take(stage1_.v_b(), &slot_storage_);
  if (record_slots_) {
    SlotRecord rec;
    rec.t = t_filter_;
    rec.gyro_bias = stage1_.gyroBias();
    for (const SlotScan& s : scans) {
      rec.scans.push_back(*s.scan);
      rec.omega_b.push_back(s.omega_b);
      rec.velocity_offset_b.push_back(s.velocity_offset_b);
    }
    slot_records_.push_back(std::move(rec));
  }
  EgoVelocityResult ego;
  {
    ScopedTimer timer(stats_, "ego_velocity");
    ego = ego_solver_.solve(scans, &stats_);
  }
  stats_.count("radar/slots");
  stats_.count(std::string("ego_velocity/") + toString(ego.status));

  using Verdict = StandstillDetector::RadarVerdict;
  Verdict verdict = Verdict::kNone;
  if (ego.status == EgoVelocityResult::Status::kStatic) verdict = Verdict::kStatic;
  if (ego.status == EgoVelocityResult::Status::kOk) verdict = standstill_.verdictForSpeed(ego.v_b.norm());
  // A radar that says "moving" against the filter (e.g. only pedestrians in view of a standing
  // robot, static clutter removal having deleted the walls) has no vote on standstill.
  if (verdict == Verdict::kMoving && initialized() && options_.stage1.velocity_gate_chi2 > 0.0 &&
      stage1_.velocityNis(ego.v_b, ego.cov) > options_.stage1.velocity_gate_chi2) {
    verdict = Verdict::kNone;
    stats_.count("radar/moving_verdict_rejected");
  }
  // Nor has a solution too uncertain to start a moving filter (ghosts and people around a robot at
  // rest): its own covariance lets it through the gate. Driving, the gated zero velocity still
  // refuses a standstill the filter's velocity contradicts.
  if (verdict == Verdict::kMoving && !certainEnoughToMove(ego)) {
    verdict = Verdict::kNone;
    stats_.count("radar/uncertain_moving_verdict_ignored");
  }
  standstill_.addRadar(t_slot, verdict);

  if (!initialized()) {
    tryInitialize(&ego);
    gyro_sum_.setZero();
    gyro_count_ = 0;
    if (!initialized()) return;
  }

  ScopedTimer update_timer(stats_, "filter_update");
  // The detector judges a 0.4 s window; the slot's own mean rate catches a turn starting inside it.
  const Eigen::Vector3d slot_rate = gyro_count_ > 0
                                        ? Eigen::Vector3d(gyro_sum_ / gyro_count_ - stage1_.gyroBias())
                                        : Eigen::Vector3d::Zero();
  const bool slot_turning = gyro_count_ > 0 && slot_rate.norm() > options_.standstill.max_rate;
  const double slot_yaw_rate = slot_rate.z();
  BiasAwareEkf::StandstillUpdate standstill;
  const bool quiet = standstill_.isQuiet(t_filter_) && !slot_turning;
  const bool settled = quiet && standstill_.isStatic(t_filter_);
  if (settled) {
    standstill.velocity = stage1_.updateGatedZeroVelocity();
    if (!standstill.velocity) stats_.count("standstill/zero_velocity_gated");
  } else {
    stage1_.endStandstillAttempts();
  }
  // Gyro slots are gathered while quiet (a robot rolling to a stop does not turn) and released once
  // a zero velocity is taken; a refused one, or the end of the quiet, drops them.
  if (quiet && (standstill.velocity || !settled)) {
    const double rate_sigma = standstillGyroSigma();
    const double standstill_age_s = standstill_.staticDuration(t_filter_);
    if (record_slots_ && !slot_records_.empty()) {
      SlotTerms& terms = slot_records_.back().terms;
      terms.zero_rate_sample_sigma = rate_sigma;
      terms.quiet = true;
      terms.standstill_age_s = standstill_age_s;
    }
    if (gyro_count_ > 0) rate_slots_.add(t_slot, standstill_age_s, {gyro_sum_, gyro_count_, rate_sigma});
    if (standstill.velocity) standstill.rate = applyPendingRates(t_filter_);
  } else {
    stats_.count("standstill/rate_slots_dropped", static_cast<std::int64_t>(rate_slots_.drop()));
  }
  const bool is_static = standstill.velocity && standstill.rate;
  if (standstill.velocity) {
    stats_.count("standstill/updates");
    if (mode_3d_) {
      stage2_3d_.updateZeroVelocity();
    } else {
      stage2_2d_.updateZeroVelocity();
    }
  } else if (const std::optional<double> sigma =
                 standstill_.accelerating() ? std::nullopt : silentRadarSigma(scans, ego)) {
    // Gated: empty scans from a rig driving where nothing reflects must not stop a confident filter.
    if (options_.stage1.velocity_gate_chi2 > 0.0 &&
        stage1_.zeroVelocityNis(*sigma) > options_.stage1.velocity_gate_chi2) {
      stats_.count("radar/silent_slot_gated");
    } else {
      applySilentRadar(*sigma);
    }
  } else if (ego.ok()) {
    const bool zero_bin = ego.status == EgoVelocityResult::Status::kStatic;
    if (zero_bin) {
      // Every point in the zero-Doppler bin: v = 0 to within the bin, even while the IMU is
      // still shaking (a robot braking, a rig being set down). No gyro calibration here.
      const double s = 0.5 * options_.ego_velocity.zero_doppler_abs;
      ego.cov = Eigen::Matrix3d::Identity() * s * s;
      stats_.count("radar/zero_velocity_updates");
      stage1_.updateZeroVelocity(s);
      stats_.count("stage1/velocity_updates");
    } else if (stage1_.updateBodyVelocity(ego.v_b, ego.cov, stage1_.v_b())) {
      stats_.count("stage1/velocity_updates");
    } else {
      stats_.count("stage1/velocity_gated");
    }
    bool accepted;
    if (mode_3d_) {
      accepted = stage2_3d_.updateBodyVelocity(ego.v_b, ego.cov, stage2_3d_.v_b());
    } else {
      accepted = stage2_2d_.updateSpeed(ego.v_b.x(), ego.cov(0, 0));
    }
    stats_.count(accepted ? "stage2/velocity_updates" : "stage2/velocity_gated");
    if (ego.status == EgoVelocityResult::Status::kOk) applyNonHolonomic(ego, slot_yaw_rate);
  }
  if (baro_.enabled()) {
    applyBarometer();
    recordBarometer();
  }
  // Gravity removal with the IMU's own orientation when it has one (roll/pitch only).
  if (options_.ahrs_tilt_sigma > 0.0 && last_imu_ && last_imu_->has_orientation) {
    stage1_.updateTilt(last_imu_->q_wb, options_.ahrs_tilt_sigma);
    stats_.count("stage1/tilt_updates");
  }
  if (!mode_3d_) {
    const double s = options_.stage2.yaw_update_sigma;
    stage2_2d_.updateYaw(headingMeasurement(), s * s);
  }
  // AHRS heading drift: whatever the AHRS yaw does while the robot stands still is drift.
  if (last_imu_ && last_imu_->has_orientation) {
    const double yaw = yawOf(last_imu_->q_wb);
    if (is_static && ahrs_static_yaw_) ahrs_yaw_offset_ += wrapAngle(yaw - *ahrs_static_yaw_);
    ahrs_static_yaw_ = is_static ? std::optional<double>(yaw) : std::nullopt;
  }
  gyro_sum_.setZero();
  gyro_count_ = 0;
  const Eigen::Vector2d dp_w = stage1_.takePositionCorrection();
  if (dp_w.squaredNorm() > 0.0) {
    if (mode_3d_) {
      stage2_3d_.shiftPosition(dp_w);
    } else {
      stage2_2d_.shiftPosition(dp_w);
    }
    stats_.count("stage2/position_corrections");
    handover_.total += dp_w;
    // Each slot's correction is noisy; what a standstill moved in all is their sum.
    if (is_static) {
      if (handover_.stops.add(t_filter_)) handover_.current.setZero();
      handover_.current += dp_w;
      handover_.largest_m = std::max(handover_.largest_m, handover_.current.norm());
    }
  }

  NavState state = currentState();
  state.is_static = is_static;
  emitSlotOutput(std::move(state), std::move(ego));
}

void MrioEkf::tryInitialize(const EgoVelocityResult* radar) {
  if (!last_imu_) return;
  const Timestamp t = last_imu_->t;
  const auto level = [&](const Eigen::Quaterniond& q) {
    // The odometry frame starts at yaw 0.
    return Eigen::Quaterniond(Eigen::AngleAxisd(-yawOf(q), Eigen::Vector3d::UnitZ()) * q).normalized();
  };
  if (standstill_.staticDuration(t) >= options_.standstill.init_static_s) {
    std::ostringstream how;
    how << "initialised at t=" << formatTime(t) << " on a standstill detected in the data (IMU quiet "
        << standstill_.windowSamples() << " samples, radar not moving); gyro bias from its mean";
    const std::string ahrs_note = checkAhrsAgainstGravity(t);
    const Eigen::Quaterniond q =
        last_imu_->has_orientation ? level(last_imu_->q_wb) : attitudeFromGravity(standstill_.meanAccel());
    initializeAt(t, q, Eigen::Vector3d::Zero(), standstill_.meanGyro(), options_.stage1.init_gyro_bias_sigma,
                 how.str());
    if (!ahrs_note.empty()) notes_.push_back(ahrs_note);
    // The window's mean is the first gyro calibration (the zero-rate slots only start after it).
    const double sigma = stage1_.zeroRateSampleSigma(standstillGyroSigma());
    if (standstill_.windowSamples() > 0 && sigma > 0.0) {
      gyro_calibration_ = {
          standstill_.windowSamples(), standstill_.windowSamples() / (sigma * sigma), {1, t}};
    }
    return;
  }
  if (!radar) return;
  if (radar->status != EgoVelocityResult::Status::kOk ||
      radar->v_b.norm() <= options_.standstill.moving_speed || !certainEnoughToMove(*radar)) {
    moving_confirmation_.reset();
    return;
  }
  if (!moving_confirmation_.confirm(t, radar->v_b, radar->cov)) return;
  {
    std::ostringstream how;
    how << "initialised at t=" << formatTime(t)
        << " while moving (no standstill before two agreeing radar velocities); "
        << "gyro bias starts at zero";
    const Eigen::Quaterniond q =
        last_imu_->has_orientation ? level(last_imu_->q_wb) : attitudeFromGravity(standstill_.meanAccel());
    initializeAt(t, q, radar->v_b, Eigen::Vector3d::Zero(), options_.dynamic_init_gyro_bias_sigma, how.str());
  }
}

void MrioEkf::initializeAt(Timestamp t, const Eigen::Quaterniond& q_wb, const Eigen::Vector3d& v_b,
                           const Eigen::Vector3d& b_g, double gyro_bias_sigma, const std::string& how) {
  stage1_.initialize(q_wb, q_wb * v_b, b_g, gyro_bias_sigma);
  const double sv = options_.stage1.init_velocity_sigma;
  stage2_3d_.initialize(Eigen::Vector3d::Zero(), v_b, sv);
  stage2_2d_.initialize(0.0, 0.0, v_b.x(), yawOf(q_wb), sv);
  if (last_imu_ && last_imu_->has_orientation) ahrs_yaw_offset_ = yawOf(last_imu_->q_wb) - yawOf(q_wb);
  t_filter_ = t;
  // The odometry origin is at height 0.
  if (baro_.enabled() && baro_.setReference(t, 0.0) && !baro_.implausible())
    stage2_3d_.startBarometer(baro_.referenceSigma());
  notes_.push_back(how);
  stats_.count("init/time_ns", t);
}

double MrioEkf::standstillGyroSigma() const {
  return options_.zero_rate_sigma_min > 0.0 ? std::max(standstill_.gyroStdMax(), options_.zero_rate_sigma_min)
                                            : -1.0;
}

bool MrioEkf::certainEnoughToMove(const EgoVelocityResult& radar) const {
  return radar.sigmasBelow(options_.radar_moving_max_sigma);
}

std::string MrioEkf::checkAhrsAgainstGravity(Timestamp t) {
  if (!last_imu_ || !last_imu_->has_orientation) return "";
  const Eigen::Vector3d up_gravity_b = standstill_.meanAccel().normalized();
  const Eigen::Vector3d up_ahrs_b = last_imu_->q_wb.conjugate() * Eigen::Vector3d::UnitZ();
  const double error_deg = std::acos(std::clamp(up_gravity_b.dot(up_ahrs_b), -1.0, 1.0)) * kDegPerRad;
  if (!(error_deg > options_.ahrs_max_tilt_error_deg)) return "";
  ahrs_trusted_ = false;
  last_imu_->has_orientation = false;
  char buf[320];
  std::snprintf(buf, sizeof(buf),
                "IMU orientation not used: at the standstill at t=%s its tilt differs from the gravity "
                "direction by %.1f deg (ahrs_max_tilt_error_deg %.1f); roll and pitch come from the gyro "
                "and gravity instead",
                formatTime(t).c_str(), error_deg, options_.ahrs_max_tilt_error_deg);
  return buf;
}

double MrioEkf::headingMeasurement() const {
  if (options_.heading_source == "ahrs" && last_imu_ && last_imu_->has_orientation)
    return wrapAngle(yawOf(last_imu_->q_wb) - ahrs_yaw_offset_);
  return yawOf(stage1_.q_wb());
}

Eigen::Quaterniond MrioEkf::outputAttitude() const {
  if (mode_3d_) return stage1_.q_wb();
  const Eigen::Matrix3d R = stage1_.q_wb().toRotationMatrix();
  return Eigen::Quaterniond(rotationFromRpy(rollOf(R), pitchOf(R), stage2_2d_.yaw())).normalized();
}

NavState MrioEkf::currentState() const {
  NavState s;
  s.t = t_filter_;
  s.q_wb = outputAttitude();
  if (mode_3d_) {
    s.p_wb = stage2_3d_.p_w();
    s.v_b = stage2_3d_.v_b();
  } else {
    s.p_wb = Eigen::Vector3d(stage2_2d_.state()(0), stage2_2d_.state()(1), z_2d_);
    s.v_b = Eigen::Vector3d(stage2_2d_.speed(), 0.0, 0.0);
  }
  s.v_w = s.q_wb * s.v_b;
  s.gyro_bias = stage1_.gyroBias();
  s.accel_bias = stage1_.accelBias();
  s.accel_bias_var = stage1_.accelBiasVariance();
  if (last_imu_) {
    s.omega_b = last_imu_->gyro_b - s.gyro_bias;
    s.accel_corrected_b = stage1_.correctedAccel(last_imu_->accel_b);
  }
  return s;
}

}  // namespace mrio
