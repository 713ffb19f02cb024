#include "mrio/estimators/dead_reckoning/radar_gyro_dead_reckoning.h"

#include <algorithm>
#include <stdexcept>

#include "mrio/core/so3.h"
#include "mrio/estimators/mrio_ekf/mrio_ekf.h"

namespace mrio {

namespace {
// [s] the radar slot period, and the longest gap over which one velocity confirms another.
constexpr double kMinSlotGap = 0.1, kMaxSlotGap = 0.25;
// A silent slot is a stop when the held speed is within this many of its sigmas of zero.
constexpr double kSilentStopSigmas = 3.0;
// Points a radar must hold in a slot to count towards start_min_radars.
constexpr std::size_t kStartPoints = 3;
// [m/s] Slower first solves start a standstill without that support: a robot driving off from
// rest shows a few points of slow walls first, before most of its radars see them.
constexpr double kStartSupportSpeed = 0.25;

int radarsWithPoints(const std::vector<SlotScan>& scans, std::size_t min_points) {
  std::vector<int> ids;
  for (const SlotScan& s : scans)
    if (s.scan->points.size() >= min_points &&
        std::find(ids.begin(), ids.end(), s.scan->radar_id) == ids.end())
      ids.push_back(s.scan->radar_id);
  return static_cast<int>(ids.size());
}
}  // namespace

void visitOptions(OptionsVisitor& v, DeadReckoningOptions& o) {
  v.section("ego_velocity", [&](OptionsVisitor& s) { visitOptions(s, o.ego_velocity); });
  v.section("standstill", [&](OptionsVisitor& s) { visitOptions(s, o.standstill); });
  v.field("slot_window_s", o.slot_window_s);
  v.field("max_accel", o.max_accel);
  v.field("radar_max_sigma", o.radar_max_sigma);
  v.field("silent_min_radars", o.silent_min_radars);
  v.field("start_min_radars", o.start_min_radars);
  v.field("rate_settle_s", o.rate_settle_s);
  v.field("rate_lookahead_s", o.rate_lookahead_s);
}

std::string DeadReckoningOptions::validate() const {
  for (const std::string& e : {ego_velocity.validate(), standstill.validate()})
    if (!e.empty()) return e;
  if (!(slot_window_s >= 0.0 && slot_window_s <= 0.2)) return "slot_window_s must be in [0, 0.2] s";
  if (!(max_accel > 0.0)) return "max_accel must be > 0";
  if (!(radar_max_sigma > 0.0)) return "radar_max_sigma must be > 0";
  if (silent_min_radars < 0 || start_min_radars < 0)
    return "silent_min_radars and start_min_radars must be >= 0";
  if (!(rate_settle_s >= 0.0 && rate_lookahead_s >= 0.0))
    return "rate_settle_s and rate_lookahead_s must be >= 0";
  return "";
}

RadarGyroDeadReckoning::RadarGyroDeadReckoning(const DeadReckoningOptions& options, const Rig& rig)
    : options_(options),
      rig_(rig),
      imu_frontend_(rig.T_bi),
      ego_solver_(options.ego_velocity, rig),
      standstill_(options.standstill),
      slots_(options.slot_window_s, static_cast<int>(rig.radars.size())),
      static_gyro_(options.rate_settle_s, options.rate_lookahead_s) {
  const std::string e = options_.validate();
  if (!e.empty()) throw std::invalid_argument("dead-reckoning options: " + e);
}

void RadarGyroDeadReckoning::addImu(const ImuSample& raw) {
  const BodyImu imu = imu_frontend_.toBody(raw);
  if (last_imu_ && imu.t <= last_imu_->t) return;
  standstill_.setGyroBias(b_g_, initialized_);
  standstill_.addImu(imu.t, imu.accel_b, imu.gyro_b);
  if (slots_.dueAt(imu.t)) processSlot();
  const bool is_static = standstill_.staticDuration(imu.t) >= options_.standstill.init_static_s;
  if (is_static && !was_static_) {
    static_gyro_sum_.setZero();
    static_gyro_n_ = 0;
  }
  if (!is_static) static_gyro_.drop();
  was_static_ = is_static;
  if (is_static) {
    // Standstill: the mean gyro over its interior is the bias (until there is one, the detector's
    // window mean); the mean specific force gives the tilt.
    static_gyro_.add(imu.t, standstill_.staticDuration(imu.t), {imu.t, imu.gyro_b});
    static_gyro_.release(imu.t, [&](const std::pair<Timestamp, Eigen::Vector3d>& g) {
      if (static_gyro_n_ == 0) static_gyro_first_ = g.first;
      static_gyro_last_ = g.first;
      static_gyro_sum_ += g.second;
      ++static_gyro_n_;
    });
    // The interior mean replaces the bias only once it spans the detector's own window: the mean
    // of a few samples is off by more than max_rate and would end the standstill as a "turn".
    if (static_gyro_n_ > 0 &&
        toSeconds(static_gyro_last_ - static_gyro_first_) >= options_.standstill.window_s) {
      b_g_ = static_gyro_sum_ / static_gyro_n_;
    } else if (!initialized_) {
      b_g_ = standstill_.meanGyro();
    }
    const Eigen::Quaterniond tilt = attitudeFromGravity(standstill_.meanAccel());
    const double yaw = initialized_ ? yawOf(q_wb_) : 0.0;
    q_wb_ = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * tilt);
    v_b_.setZero();
    last_velocity_t_ = imu.t;  // standing still is a known velocity
    if (!initialized_)
      notes_.push_back("initialised at t=" + formatTime(imu.t) + " on a detected standstill");
    initialized_ = true;
  } else if (initialized_ && last_imu_) {
    const double dt = toSeconds(imu.t - last_imu_->t);
    const Eigen::Vector3d w = 0.5 * (imu.gyro_b + last_imu_->gyro_b) - b_g_;
    const Eigen::Quaterniond q_mid = q_wb_ * expQuat(0.5 * w * dt);
    p_w_ += q_mid * v_b_ * dt;
    q_wb_ = (q_wb_ * expQuat(w * dt)).normalized();
  }
  last_imu_ = imu;
}

void RadarGyroDeadReckoning::addRadarScan(const RadarScan& scan) {
  if (slots_.closesBefore(scan)) processSlot();
  slots_.add(scan, v_b_, last_imu_ ? Eigen::Vector3d(last_imu_->gyro_b - b_g_) : Eigen::Vector3d::Zero());
  if (slots_.dueAt(scan.t)) processSlot();
}

void RadarGyroDeadReckoning::processSlot() {
  ScopedTimer timer(stats_, "radar_slot");
  const Timestamp t_slot = slots_.firstTime();
  const Eigen::Vector3d omega =
      last_imu_ ? Eigen::Vector3d(last_imu_->gyro_b - b_g_) : Eigen::Vector3d::Zero();
  const std::vector<SlotScan> scans = slots_.take(v_b_, &slot_storage_);
  EgoVelocityResult ego = ego_solver_.solve(scans, &stats_);
  const std::optional<double> silent =
      silentSlotSigma(scans, ego.n_points, rig_, options_.silent_min_radars, options_.ego_velocity.min_points,
                      options_.ego_velocity.zero_doppler_abs);
  const bool silent_stop = silent && v_b_.norm() < kSilentStopSigmas * *silent && !standstill_.accelerating();
  if (silent_stop) stats_.count("radar/silent_stops");
  const bool certain = ego.ok() && ego.sigmasBelow(options_.radar_max_sigma);
  if (ego.ok() && !certain) stats_.count("radar/uncertain_velocity");
  // Held at zero since a stop: a fast first solve seen by too few radars is not taken (it may
  // still end the standstill, so the tilt is not averaged over an acceleration).
  const bool unsupported_start =
      certain && v_b_.isZero() && ego.v_b.norm() > kStartSupportSpeed &&
      radarsWithPoints(scans, kStartPoints) <
          std::min(options_.start_min_radars, static_cast<int>(rig_.radars.size()));
  if (unsupported_start) stats_.count("radar/start_without_support");
  using Verdict = StandstillDetector::RadarVerdict;
  // Plausibility instead of a filter: no vehicle changes speed faster than max_accel (a standing
  // robot that sees only walking people gets their velocity from the solve). A bigger change, as
  // after a blind spell, must be confirmed by the next slot: a single ghost-dominated scan is not.
  const auto reachable = [&](const Eigen::Vector3d& from, Timestamp t_from) {
    const double dt = std::clamp(toSeconds(t_slot - t_from), kMinSlotGap, kMaxSlotGap);
    return (ego.v_b - from).norm() < options_.max_accel * dt + 0.2;
  };
  bool plausible = !last_velocity_t_ || reachable(v_b_, last_velocity_t_);
  if (certain && !plausible && candidate_ && toSeconds(t_slot - candidate_->t) <= kMaxSlotGap &&
      reachable(candidate_->v_b, candidate_->t)) {
    plausible = true;
    stats_.count("radar/confirmed_velocity_jump");
  }
  if (certain && !plausible) {
    stats_.count("radar/implausible_velocity");
    candidate_ = Candidate{t_slot, ego.v_b};
  }
  if (certain && plausible) {
    last_velocity_t_ = t_slot;
    candidate_.reset();
  }
  const bool trusted = certain && plausible && ego.status == EgoVelocityResult::Status::kOk;
  const Verdict speed_verdict = trusted ? standstill_.verdictForSpeed(ego.v_b.norm()) : Verdict::kNone;
  const bool moving = speed_verdict == Verdict::kMoving;
  const bool static_verdict =
      ego.status == EgoVelocityResult::Status::kStatic || silent_stop || speed_verdict == Verdict::kStatic;
  standstill_.addRadar(t_slot, static_verdict ? Verdict::kStatic
                               : moving       ? Verdict::kMoving
                                              : Verdict::kNone);
  if (!initialized_) return;
  if (certain && plausible && !unsupported_start) v_b_ = ego.v_b;
  if (silent_stop) {
    v_b_.setZero();
    last_velocity_t_ = t_slot;
  }
  NavState state;
  state.t = last_imu_ ? last_imu_->t : 0;
  state.q_wb = q_wb_;
  state.p_wb = p_w_;
  state.v_b = v_b_;
  state.v_w = q_wb_ * v_b_;
  state.gyro_bias = b_g_;
  state.omega_b = omega;
  emitSlotOutput(std::move(state), std::move(ego));
}

void RadarGyroDeadReckoning::finish() {
  if (!slots_.empty()) processSlot();
}

}  // namespace mrio
