#pragma once
// `mrio-ekf`: the MRIO two-stage EKF front end (paper, Algorithm 1).
//   radar scans -> sensing-radius filter -> joint ego-velocity per time slot
//   IMU -> Stage I (bias-aware EKF: attitude, velocity, accel offset, gyro bias)
//       -> Stage II (pose EKF, 2d or 3d) with asynchronous radar-velocity and yaw updates
//          (and barometric height in 3d, if the input has a barometer)
// Standstills are detected from the data and used for initialisation, zero-velocity updates
// and gyro-bias calibration.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mrio/core/options_visitor.h"
#include "mrio/estimators/common/barometer.h"
#include "mrio/estimators/common/estimator_base.h"
#include "mrio/estimators/common/imu_frontend.h"
#include "mrio/estimators/common/motion_confirmation.h"
#include "mrio/estimators/common/nonholonomic.h"
#include "mrio/estimators/common/radar_slot.h"
#include "mrio/estimators/common/slot_terms.h"
#include "mrio/estimators/common/standstill_detector.h"
#include "mrio/estimators/ego_velocity/ego_velocity.h"
#include "mrio/estimators/estimator.h"
#include "mrio/estimators/stage1/bias_aware_ekf.h"
#include "mrio/estimators/stage2/pose_ekf.h"

namespace mrio {

void visitOptions(OptionsVisitor& v, EgoVelocityOptions& o);

struct MrioEkfOptions {
  EgoVelocityOptions ego_velocity;
  Stage1Options stage1;
  Stage2Options stage2;
  StandstillOptions standstill;
  BaroOptions baro;  ///< barometric height into Stage II (3d), when the run has a pressure topic
  /// Ground-robot constraint on Stage II's (3d) body velocity; 2d has it built in (speed along x).
  NonHolonomicOptions nonholonomic;
  /// Scans of different radars within this span form one slot (one joint solve, motion
  /// compensated); a slot closes early once every radar is in. ~ one radar cycle.
  double slot_window_s = 0.095;
  std::string heading_source = "gyro";  ///< "gyro" (Stage I yaw) or "ahrs" (IMU yaw, drift-compensated)
  /// [rad] AHRS roll/pitch fused into Stage I when present (<= 0 off). Weak on purpose: an AHRS tilt
  /// is accelerometer-derived, time-correlated and pulled by accelerations, not white noise at 10 Hz.
  /// Loosening it as the window does (WindowOptions: 0.12) did not help here: 0.15 gave mean 3D ATE
  /// 0.275 -> 0.279 m (Pixhawk loops) and 0.597 -> 0.609 m (slopes) on simulated runs.
  double ahrs_tilt_sigma = 0.05;
  /// Gyro-bias calibration uses the interior of a standstill only. A robot rolling to a stop still
  /// turns by hundredths of deg/s for a second after the radar and IMU say static, and one starting
  /// off turns that slowly before they say moving; taken as zero rate, that is a bias error of the
  /// same size (1 deg of heading per 100 s). Slots are left out for `standstill_rate_settle_s` after
  /// a standstill starts and are used `standstill_rate_lookahead_s` late, once the standstill has
  /// outlasted them by that much (those still pending when it ends are dropped).
  double standstill_rate_settle_s = 0.8;
  double standstill_rate_lookahead_s = 0.6;
  /// [rad/s] The zero-rate pseudo-measurement's per-sample sigma is the gyro's own scatter over the
  /// standstill detector's window (largest axis), but not below this; <= 0: stage1.zero_rate_sigma
  /// fixed. A fixed 2e-3 is 2x a Pixhawk's white noise and 30x a VN-100's, so a short standstill
  /// barely moved their bias.
  double zero_rate_sigma_min = 2e-4;
  /// A slot in which at least this many radars reported scans but fewer than min_points points
  /// survived in all: with static clutter removal that means every radar moves slower than about a
  /// Doppler bin (a robot pivoting on the spot, stopping or starting), so v_b = 0 is taken with
  /// sigma zero_doppler_abs + the largest lever-arm speed |omega x p_br|; 0 disables. Without it
  /// the filter coasts on the IMU through a pivot (0.3 m/s and 0.5 m in 8 s on simulated slopes).
  int silent_radar_min_radars = 3;
  double dynamic_init_gyro_bias_sigma = 0.02;  ///< [rad/s] when the run starts moving
  /// [m/s] a radar velocity says "moving" (starts a moving filter, ends a standstill) only if each
  /// axis' sigma is below this. A robot at rest whose scans hold only ghosts and people yields
  /// metres-per-second solutions with sigmas of metres per second: two of those agree with each
  /// other, and each passes the filter's gate, within their covariances.
  double radar_moving_max_sigma = 0.25;
  /// [deg] the IMU's orientation is dropped for the run when its tilt differs from the gravity
  /// direction by more than this at the initial standstill (AHRS specs: ~0.5-1 deg)
  double ahrs_max_tilt_error_deg = 5.0;
  /// Radars silent this many periods: each counts as having sent an empty scan per period (drivers
  /// that publish nothing at rest; see MissingScanFiller); <= 0: off.
  double missing_scans_after_periods = 3.0;
  double max_imu_gap_s = 0.1;    ///< longer gaps are reported and bridged with one step
  bool output_imu_rate = false;  ///< also output a state at every IMU sample
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, MrioEkfOptions& o);

class MrioEkf : public EstimatorBase {
 public:
  MrioEkf(const MrioEkfOptions& options, const Rig& rig);  ///< throws on invalid options
  std::string name() const override { return "mrio-ekf"; }
  void addImu(const ImuSample& imu) override;
  void addRadarScan(const RadarScan& scan) override;
  /// Buffered; each slot's readings are averaged into one height update (BaroOptions).
  void addPressure(const PressureSample& pressure) override;
  void finish() override;

  bool initialized() const { return stage1_.initialized(); }
  const BiasAwareEkf& stage1() const { return stage1_; }
  /// False once the IMU's own orientation disagreed with gravity at the initial standstill (then it
  /// is not used: e.g. a driver that fills in identity with zero covariance).
  bool ahrsTrusted() const { return ahrs_trusted_; }
  /// Current state (valid once initialised).
  NavState currentState() const;

  /// One closed radar slot as the front end solved it, for a back end (see mrio-window).
  struct SlotRecord {
    Timestamp t = 0;  ///< the slot's reference time (the output state's time)
    std::vector<RadarScan> scans;
    std::vector<Eigen::Vector3d> omega_b;                 ///< bias-corrected body rate per scan
    std::vector<Eigen::Vector3d> velocity_offset_b;       ///< v_b(scan) - v_b(t) per scan
    Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();  ///< the front end's at the slot
    SlotTerms terms;                                      ///< what else the front end applied at the slot
  };
  /// Records every closed slot (off by default: costs a copy of the scans).
  void setRecordSlots(bool on) { record_slots_ = on; }
  /// Slots closed since the last call, in time order.
  std::vector<SlotRecord> takeSlotRecords() {
    std::vector<SlotRecord> out;
    out.swap(slot_records_);
    return out;
  }

 private:
  void processSlot();
  /// The barometer's readings since the last slot, as one height update.
  void applyBarometer();
  void recordBarometer();  ///< the offset's state into the slot's record
  /// Run-summary note: how well standstills calibrated the yaw-rate bias, and what it costs in heading.
  std::string headingBudgetNote() const;
  /// Empty scans for every radar when the radars have been silent too long.
  void fillMissingScans(Timestamp t);
  void tryInitialize(const EgoVelocityResult* radar);
  void initializeAt(Timestamp t, const Eigen::Quaterniond& q_wb, const Eigen::Vector3d& v_b,
                    const Eigen::Vector3d& b_g, double gyro_bias_sigma, const std::string& how);
  void propagate(const BodyImu& imu);
  Eigen::Quaterniond outputAttitude() const;
  double headingMeasurement() const;
  /// The gyro's per-sample scatter at the current standstill for zero-rate terms (the detector's,
  /// floored at zero_rate_sigma_min); -1 when zero_rate_sigma_min <= 0 (stage1_.zeroRateSampleSigma resolves
  /// it).
  double standstillGyroSigma() const;
  /// Every axis' sigma below radar_moving_max_sigma: certain enough to say "moving".
  bool certainEnoughToMove(const EgoVelocityResult& radar) const;
  /// At the initial standstill: drops the IMU's orientation for the run if it contradicts gravity;
  /// returns the note saying so (empty when it is kept).
  std::string checkAhrsAgainstGravity(Timestamp t);
  /// The ground-robot constraint at a moving slot (3d): the check learns from the slot's radar
  /// solve, then Stage II takes the axes it allows.
  void applyNonHolonomic(const EgoVelocityResult& ego, double yaw_rate);

  MrioEkfOptions options_;
  Rig rig_;
  ImuFrontend imu_frontend_;
  EgoVelocitySolver ego_solver_;
  StandstillDetector standstill_;
  BiasAwareEkf stage1_;
  PoseEkf2d stage2_2d_;
  PoseEkf3d stage2_3d_;
  bool mode_3d_;
  NonHolonomicCheck nonholonomic_;

  std::optional<BodyImu> last_imu_;
  Timestamp t_filter_ = 0;  ///< time the filters are propagated to
  double z_2d_ = 0.0;       ///< height integrated outside the 2d filter

  // Current slot: scans and the filter's predicted body velocity at its first scan.
  RadarSlotAssembler slots_;
  std::vector<RadarScan> slot_storage_;

  // Gyro accumulated since the last slot (zero-rate updates during standstill).
  Eigen::Vector3d gyro_sum_ = Eigen::Vector3d::Zero();
  int gyro_count_ = 0;
  // Standstill slots for the zero-rate update, trimmed to the standstill's interior.
  struct RateSlot {
    Eigen::Vector3d gyro_sum;
    int count;
    double sample_sigma;  ///< <= 0: stage1's fixed one
  };
  StandstillInterior<RateSlot> rate_slots_;
  /// Zero-rate updates for the slots the standstill has outlasted; false if one was gated.
  bool applyPendingRates(Timestamp t);
  /// The v_b = 0 sigma for a slot whose radars all came back (nearly) empty, if it is one.
  void applySilentRadar(double sigma);
  std::optional<double> silentRadarSigma(const std::vector<SlotScan>& scans,
                                         const EgoVelocityResult& ego) const;
  // Initialising while moving takes two agreeing radar solutions.
  MotionConfirmation moving_confirmation_;
  // AHRS heading drift learned at standstills.
  double ahrs_yaw_offset_ = 0.0;
  std::optional<double> ahrs_static_yaw_;
  bool record_slots_ = false;
  std::vector<SlotRecord> slot_records_;
  // Counts stops from events that come every slot of a stop (updates > 2.5 s apart: separate stops).
  struct StopCounter {
    int count = 0;
    Timestamp last_t = 0;
    /// An event at t; true when it starts a new stop.
    bool add(Timestamp t);
  };
  // Standstill gyro calibration taken so far: samples and their information (sum n / sigma^2).
  struct GyroCalibration {
    std::int64_t samples = 0;
    double information = 0.0;  ///< [1/(rad/s)^2]
    StopCounter stops;         ///< separate stops that contributed
  };
  GyroCalibration gyro_calibration_;
  double imu_dt_sum_ = 0.0;  ///< [s] propagated, for the mean IMU period
  std::int64_t imu_steps_ = 0;
  bool heading_note_added_ = false;
  // Position corrections Stage I handed to Stage II (position_coupling), summed per standstill.
  struct PositionHandover {
    Eigen::Vector2d current = Eigen::Vector2d::Zero();  ///< of the standstill going on
    Eigen::Vector2d total = Eigen::Vector2d::Zero();    ///< over the run, moving or not
    StopCounter stops;
    double largest_m = 0.0;  ///< the largest net correction of one standstill
  } handover_;
  MissingScanFiller missing_scans_;
  bool ahrs_trusted_ = true;
  BaroAltimeter baro_;
};

}  // namespace mrio
