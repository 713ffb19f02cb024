#pragma once
// Standstill from the data: the radar says static (or, with static clutter removal, says
// nothing) and the IMU is quiet over a sliding window. No fixed initial static duration.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <deque>
#include <optional>
#include <string>
#include <utility>

#include "mrio/core/options_visitor.h"
#include "mrio/core/time.h"

namespace mrio {

struct StandstillOptions {
  double window_s = 0.4;        ///< IMU statistics window
  double gyro_std_max = 0.02;   ///< [rad/s] per-axis std in the window
  double accel_std_max = 0.15;  ///< [m/s^2] per-axis std in the window
  double moving_speed = 0.08;   ///< [m/s] radar speed above this means moving
  /// [m/s] a trusted radar speed below this means static; between the two it says nothing (a robot
  /// rolling to a stop at 0.06 m/s is not standing, and clutter removal soon leaves it no points).
  double static_speed = 0.04;
  /// [rad/s] |mean gyro - gyro bias| above this means turning: a steady turn on the spot has a
  /// quiet gyro and, lever arms compensated, zero Doppler, but is no standstill.
  double max_rate = 0.005;
  double max_rate_uncalibrated = 0.05;  ///< [rad/s] the same before any gyro bias is known
  double radar_memory_s = 0.35;         ///< a radar verdict holds this long
  double init_static_s = 0.5;           ///< standstill needed before a static initialisation
  /// [m/s^2] a standstill ends when the window's mean specific force (in a frame the gyro holds
  /// fixed) leaves the standstill's own mean by more than this: a robot creeping off is blind to a
  /// radar with static clutter removal and too smooth for the std test, but it accelerates. 0: off.
  double accel_shift_max = 0.04;
  double accel_shift_hold_s = 2.0;  ///< [s] how long such an acceleration keeps it "not static"
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, StandstillOptions& o);

class StandstillDetector {
 public:
  /// What a radar slot says: kMoving (a trusted solve faster than moving_speed), kStatic (a trusted
  /// solve at rest or creeping: every point in the zero bin, or slower than moving_speed), kNone
  /// (nothing to judge by: too few points, an untrusted or rejected solve).
  enum class RadarVerdict { kNone, kStatic, kMoving };
  explicit StandstillDetector(const StandstillOptions& options) : options_(options) {}

  void addImu(Timestamp t, const Eigen::Vector3d& accel_b, const Eigen::Vector3d& gyro_b);
  /// kNone keeps a recent kMoving alive until radar_memory_s after it.
  void addRadar(Timestamp t, RadarVerdict verdict);
  /// The verdict of a trusted radar solve of this speed.
  RadarVerdict verdictForSpeed(double speed) const {
    return speed > options_.moving_speed   ? RadarVerdict::kMoving
           : speed < options_.static_speed ? RadarVerdict::kStatic
                                           : RadarVerdict::kNone;
  }
  /// The current gyro bias estimate (calibrated = from a standstill or a filter).
  void setGyroBias(const Eigen::Vector3d& b_g, bool calibrated) {
    b_g_ = b_g;
    b_g_calibrated_ = calibrated;
  }
  /// IMU quiet and the radar does not say moving, and the standstill has lasted long enough for its
  /// mean specific force to be judged (accel_shift_max).
  bool isStatic(Timestamp t) const;
  bool imuQuiet() const;
  /// The specific force has left the standstill's mean (accel_shift_max), or did so within
  /// accel_shift_hold_s: the robot is creeping off, whatever a blind radar says.
  bool accelerating() const;
  bool radarSaysMoving(Timestamp t) const;
  /// IMU quiet and the radar does not say moving: isStatic without the settling test. A robot
  /// still rolling to a stop is quiet but not static; its gyro already says "no turn".
  bool isQuiet(Timestamp t) const { return rawStatic(t); }
  /// How long the detector has said quiet without interruption, at time t.
  double staticDuration(Timestamp t) const;
  /// Window means (for initialisation: gravity direction and gyro bias).
  Eigen::Vector3d meanAccel() const { return n_ ? Eigen::Vector3d(sum_a_ / n_) : Eigen::Vector3d::Zero(); }
  Eigen::Vector3d meanGyro() const { return n_ ? Eigen::Vector3d(sum_g_ / n_) : Eigen::Vector3d::Zero(); }
  int windowSamples() const { return n_; }
  /// Largest per-axis gyro standard deviation over the window (the gyro's scatter at rest).
  double gyroStdMax() const;
  /// Call after each input to track the start of the current standstill.
  void refresh(Timestamp t);

 private:
  struct Sample {
    Timestamp t;
    Eigen::Vector3d a, g;
    Eigen::Vector3d f_fixed;  ///< specific force in the gyro-held frame
  };
  bool judged() const;
  bool rawStatic(Timestamp t) const;
  void resetReference() {
    ref_sum_f_.setZero();
    ref_n_ = 0;
  }
  StandstillOptions options_;
  std::deque<Sample> window_;
  Eigen::Vector3d sum_a_ = Eigen::Vector3d::Zero(), sum_a2_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_g_ = Eigen::Vector3d::Zero(), sum_g2_ = Eigen::Vector3d::Zero();
  int n_ = 0;
  // The gyro-held frame (the bias-corrected gyro integrated), and the mean specific force in it
  // over the current standstill's samples that have left the window.
  Eigen::Quaterniond q_fixed_b_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d sum_f_ = Eigen::Vector3d::Zero(), ref_sum_f_ = Eigen::Vector3d::Zero();
  int ref_n_ = 0;
  Timestamp last_imu_t_ = 0;
  bool have_imu_ = false;
  Timestamp accelerating_until_ = 0;
  bool accel_hold_ = false;
  Eigen::Vector3d b_g_ = Eigen::Vector3d::Zero();
  bool b_g_calibrated_ = false;
  RadarVerdict last_verdict_ = RadarVerdict::kNone;
  Timestamp last_verdict_t_ = 0;
  std::optional<Timestamp> last_moving_t_;
  bool static_now_ = false;
  Timestamp static_since_ = 0;
};

/// A standstill's interior, for gyro-bias calibration. A robot rolling to a stop still turns slowly
/// after the detector says static, and one starting off turns before it says moving; so items
/// (gyro samples or slot sums) are refused for `settle_s` after the standstill starts and held until
/// the standstill has outlasted them by `lookahead_s`. Those still held when it ends are dropped.
template <class T>
class StandstillInterior {
 public:
  StandstillInterior(double settle_s, double lookahead_s) : settle_s_(settle_s), lookahead_s_(lookahead_s) {}
  /// An item at time t of a standstill that has lasted `static_for_s` so far.
  void add(Timestamp t, double static_for_s, T item) {
    if (static_for_s >= settle_s_) held_.emplace_back(t, std::move(item));
  }
  /// Passes every held item the standstill has outlasted by lookahead_s at time t to f, oldest first.
  template <class F>
  void release(Timestamp t, F&& f) {
    while (!held_.empty() && toSeconds(t - held_.front().first) >= lookahead_s_ - 1e-6) {
      f(held_.front().second);
      held_.pop_front();
    }
  }
  /// The standstill ended: drops what is held and says how many.
  std::size_t drop() {
    const std::size_t n = held_.size();
    held_.clear();
    return n;
  }

 private:
  double settle_s_, lookahead_s_;
  std::deque<std::pair<Timestamp, T>> held_;
};

}  // namespace mrio
