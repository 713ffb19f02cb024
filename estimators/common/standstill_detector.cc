#include "mrio/estimators/common/standstill_detector.h"

#include <algorithm>
#include <cmath>

#include "mrio/core/so3.h"

namespace mrio {

namespace {
/// A standstill this old, this long after the radar last saw motion, that starts accelerating is a
/// start; otherwise the robot is still rolling to a stop (a drive's deceleration fades over ~1-2 s).
constexpr double kEstablishedStandstillS = 1.0;
constexpr double kSettledAfterMovingS = 3.0;
}  // namespace

void visitOptions(OptionsVisitor& v, StandstillOptions& o) {
  v.field("window_s", o.window_s);
  v.field("gyro_std_max", o.gyro_std_max);
  v.field("accel_std_max", o.accel_std_max);
  v.field("moving_speed", o.moving_speed);
  v.field("static_speed", o.static_speed);
  v.field("max_rate", o.max_rate);
  v.field("max_rate_uncalibrated", o.max_rate_uncalibrated);
  v.field("radar_memory_s", o.radar_memory_s);
  v.field("init_static_s", o.init_static_s);
  v.field("accel_shift_max", o.accel_shift_max);
  v.field("accel_shift_hold_s", o.accel_shift_hold_s);
}

std::string StandstillOptions::validate() const {
  if (!(window_s > 0.0)) return "standstill.window_s must be > 0";
  if (!(gyro_std_max > 0.0 && accel_std_max > 0.0)) return "standstill: std thresholds must be > 0";
  if (!(moving_speed > 0.0)) return "standstill.moving_speed must be > 0";
  if (!(static_speed >= 0.0 && static_speed <= moving_speed))
    return "standstill.static_speed must be in [0, moving_speed]";
  if (!(max_rate > 0.0 && max_rate_uncalibrated >= max_rate))
    return "standstill: max_rate must be > 0 and <= max_rate_uncalibrated";
  if (radar_memory_s < 0.0 || init_static_s < 0.0 || accel_shift_hold_s < 0.0)
    return "standstill: durations must be >= 0";
  if (!(accel_shift_max >= 0.0)) return "standstill.accel_shift_max must be >= 0 (0: off)";
  return "";
}

void StandstillDetector::addImu(Timestamp t, const Eigen::Vector3d& a, const Eigen::Vector3d& g) {
  if (have_imu_) {
    const double dt = toSeconds(t - last_imu_t_);
    // Before any calibration the window's mean rate stands in for the bias (at rest they agree),
    // or an uncalibrated gyro turns the frame and fakes a shift.
    const Eigen::Vector3d b = b_g_calibrated_ || n_ == 0 ? b_g_ : Eigen::Vector3d(sum_g_ / n_);
    if (dt > 0.0) q_fixed_b_ = (q_fixed_b_ * expQuat((g - b) * dt)).normalized();
  }
  last_imu_t_ = t;
  have_imu_ = true;
  const Eigen::Vector3d f = q_fixed_b_ * a;
  window_.push_back({t, a, g, f});
  sum_f_ += f;
  sum_a_ += a;
  sum_a2_ += a.cwiseAbs2();
  sum_g_ += g;
  sum_g2_ += g.cwiseAbs2();
  ++n_;
  const Timestamp horizon = t - fromSeconds(options_.window_s);
  while (!window_.empty() && window_.front().t < horizon) {
    const Sample& s = window_.front();
    sum_a_ -= s.a;
    sum_a2_ -= s.a.cwiseAbs2();
    sum_g_ -= s.g;
    sum_g2_ -= s.g.cwiseAbs2();
    sum_f_ -= s.f_fixed;
    if (static_now_) {
      ref_sum_f_ += s.f_fixed;
      ++ref_n_;
    }
    --n_;
    window_.pop_front();
  }
  refresh(t);
}

void StandstillDetector::addRadar(Timestamp t, RadarVerdict verdict) {
  // A slot the radar could not judge (a dropped or empty frame, a rejected solve) says nothing: it
  // must not erase a recent "moving", or one lost frame of a single radar makes a cruising robot
  // with a quiet IMU "static" (measured: mrio-ekf with the front radar of the second simulator's
  // loop stopped at 0.5 m/s and ended 9 m off). "Moving" still expires after radar_memory_s.
  if (verdict == RadarVerdict::kMoving) last_moving_t_ = t;
  if (verdict != RadarVerdict::kNone || last_verdict_ != RadarVerdict::kMoving) {
    last_verdict_ = verdict;
    last_verdict_t_ = t;
  }
  refresh(t);
}

bool StandstillDetector::judged() const {
  // Once the standstill's own mean spans half a window.
  return !(options_.accel_shift_max > 0.0) || (n_ > 0 && ref_n_ >= std::max(5, n_ / 2));
}

bool StandstillDetector::accelerating() const {
  if (accel_hold_) return true;
  if (!(options_.accel_shift_max > 0.0) || n_ == 0 || !judged()) return false;
  return (sum_f_ / n_ - ref_sum_f_ / ref_n_).norm() > options_.accel_shift_max;
}

bool StandstillDetector::imuQuiet() const {
  // Need most of a window of samples before judging.
  if (n_ < 10 || window_.back().t - window_.front().t < fromSeconds(0.8 * options_.window_s)) return false;
  const Eigen::Vector3d ma = sum_a_ / n_, mg = sum_g_ / n_;
  const Eigen::Vector3d va = (sum_a2_ / n_ - ma.cwiseAbs2()).cwiseMax(0.0);
  const Eigen::Vector3d vg = (sum_g2_ / n_ - mg.cwiseAbs2()).cwiseMax(0.0);
  const double max_rate = b_g_calibrated_ ? options_.max_rate : options_.max_rate_uncalibrated;
  return va.maxCoeff() < options_.accel_std_max * options_.accel_std_max &&
         vg.maxCoeff() < options_.gyro_std_max * options_.gyro_std_max && (mg - b_g_).norm() < max_rate &&
         !accelerating();
}

double StandstillDetector::gyroStdMax() const {
  if (n_ < 2) return 0.0;
  const Eigen::Vector3d mg = sum_g_ / n_;
  return std::sqrt((sum_g2_ / n_ - mg.cwiseAbs2()).cwiseMax(0.0).maxCoeff());
}

bool StandstillDetector::radarSaysMoving(Timestamp t) const {
  return last_verdict_ == RadarVerdict::kMoving &&
         t - last_verdict_t_ <= fromSeconds(options_.radar_memory_s);
}

bool StandstillDetector::isStatic(Timestamp t) const { return rawStatic(t) && judged(); }

bool StandstillDetector::rawStatic(Timestamp t) const {
  if (!imuQuiet()) return false;
  const bool recent = t - last_verdict_t_ <= fromSeconds(options_.radar_memory_s);
  return !(recent && last_verdict_ == RadarVerdict::kMoving);
}

void StandstillDetector::refresh(Timestamp t) {
  if (accel_hold_ && t >= accelerating_until_) accel_hold_ = false;
  if (!accel_hold_ && static_now_ && accelerating()) {
    const bool moved_recently = last_moving_t_ && toSeconds(t - *last_moving_t_) < kSettledAfterMovingS;
    if (toSeconds(t - static_since_) >= kEstablishedStandstillS && !moved_recently) {
      // An established standstill ends: the robot creeps off. Held, since a new standstill would
      // judge against a mean taken while accelerating (constant acceleration would pass).
      accel_hold_ = true;
      accelerating_until_ = t + fromSeconds(options_.accel_shift_hold_s);
    } else {
      // A robot still rolling to a stop: judged afresh against what follows. It stays "quiet"
      // (staticDuration keeps counting, for the gyro calibration), but not static yet.
      resetReference();
    }
  }
  const bool s = rawStatic(t);
  if (s && !static_now_) static_since_ = t;
  if (!s) resetReference();
  static_now_ = s;
}

double StandstillDetector::staticDuration(Timestamp t) const {
  return static_now_ ? toSeconds(t - static_since_) : 0.0;
}

}  // namespace mrio
