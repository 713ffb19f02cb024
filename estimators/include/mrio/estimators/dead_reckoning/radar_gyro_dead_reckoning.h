#pragma once
// `dead-reckoning`: a deliberately simple yardstick. Attitude from the gyro (bias averaged at
// every detected standstill), position from the latest radar ego-velocity rotated into the
// world. No accelerometer beyond the initial tilt. An EKF that loses to this has a bug.
#include <optional>
#include <utility>

#include "mrio/core/options_visitor.h"
#include "mrio/estimators/common/estimator_base.h"
#include "mrio/estimators/common/imu_frontend.h"
#include "mrio/estimators/common/radar_slot.h"
#include "mrio/estimators/common/standstill_detector.h"
#include "mrio/estimators/ego_velocity/ego_velocity.h"
#include "mrio/estimators/estimator.h"

namespace mrio {

struct DeadReckoningOptions {
  /// The plain solve of the paper: no Doppler-bin refinement, no residual test (a yardstick stays simple).
  EgoVelocityOptions ego_velocity = [] {
    EgoVelocityOptions o;
    o.quantization_iterations = 0;
    o.residual_test_z = 0.0;
    return o;
  }();
  StandstillOptions standstill;
  double slot_window_s = 0.095;
  double max_accel = 5.0;  ///< [m/s^2] radar velocities implying more are ignored
  /// [m/s] a solve with any axis sigma above this is neither taken nor a "moving" verdict: a
  /// robot at rest behind static clutter removal sees only ghosts and people, whose solves read
  /// metres per second with sigmas of tenths (mrio-ekf's radar_moving_max_sigma, same default).
  double radar_max_sigma = 0.25;
  /// A slot in which this many radars reported (nearly) nothing, while the held velocity is within
  /// 3 sigma of the silence's zero (silentSlotSigma), is a stop: clutter removal leaves nothing of a
  /// robot rolling slower than its gate. Silence at speed is a blind spell and holds the velocity.
  /// 0: never.
  int silent_min_radars = 3;
  /// Leaving a standstill takes the walls, which a moving robot sees moving in most of its radars:
  /// a solve taken at rest needs at least this many radars (at most the rig's) with 3 or more
  /// points. A person walking past a robot at rest shows in one or two (the second simulator's
  /// mid-run stop: their 0.57 m/s taken for 0.9 s). 0: no such rule.
  int start_min_radars = 3;
  /// The gyro bias is the mean over a standstill's interior, as mrio-ekf takes it: samples within
  /// rate_settle_s of its start or rate_lookahead_s of its end are left out (a robot rolling to a
  /// stop or starting a pivot turns by less than any detector threshold; averaged in, that turned
  /// the heading by tens of degrees after the pivots of the simulated slope runs).
  double rate_settle_s = 0.8;
  double rate_lookahead_s = 0.6;
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, DeadReckoningOptions& o);

class RadarGyroDeadReckoning : public EstimatorBase {
 public:
  RadarGyroDeadReckoning(const DeadReckoningOptions& options, const Rig& rig);
  std::string name() const override { return "dead-reckoning"; }
  void addImu(const ImuSample& imu) override;
  void addRadarScan(const RadarScan& scan) override;
  void finish() override;

 private:
  void processSlot();
  DeadReckoningOptions options_;
  Rig rig_;
  ImuFrontend imu_frontend_;
  EgoVelocitySolver ego_solver_;
  StandstillDetector standstill_;
  bool initialized_ = false;
  std::optional<BodyImu> last_imu_;
  Eigen::Quaterniond q_wb_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_w_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_b_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_g_ = Eigen::Vector3d::Zero();
  Timestamp last_velocity_t_ = 0;
  /// A radar velocity too far from the current one, taken only if the next slot agrees with it.
  struct Candidate {
    Timestamp t = 0;
    Eigen::Vector3d v_b = Eigen::Vector3d::Zero();
  };
  std::optional<Candidate> candidate_;
  RadarSlotAssembler slots_;
  std::vector<RadarScan> slot_storage_;
  // Gyro samples of the current standstill's interior, and the sum of those released.
  StandstillInterior<std::pair<Timestamp, Eigen::Vector3d>> static_gyro_;
  Eigen::Vector3d static_gyro_sum_ = Eigen::Vector3d::Zero();
  int static_gyro_n_ = 0;
  Timestamp static_gyro_first_ = 0, static_gyro_last_ = 0;  ///< span of the released samples
  bool was_static_ = false;
};

}  // namespace mrio
