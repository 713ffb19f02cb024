#pragma once
// The back end of `mrio-window`: a fixed-lag smoother over radar time slots. Each slot holds
// R_wb, p_w (pose block), v_w, b_a, b_g (speed-bias block), unless accel_bias_rate_walk is 0 the
// accelerometer bias's rate, and with a barometer its offset b_h (a random walk); consecutive slots are tied
// by IMU preintegration, the gyro bias's random walk and the accelerometer bias's ramp, every radar point
// adds a Doppler residual, standstills add zero-velocity and gyro-bias terms, an AHRS adds roll/pitch, a
// barometer height. When the window is longer than its span the oldest slot is marginalised into a prior on
// the next one, and waits in the trail (output_lag_s) for its output while it follows the next slot.
#include <array>
#include <deque>
#include <memory>
#include <optional>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/stats.h"
#include "mrio/estimators/common/imu_frontend.h"
#include "mrio/estimators/common/slot_terms.h"
#include "mrio/estimators/estimator.h"
#include "mrio/estimators/window/factors.h"
#include "mrio/estimators/window/marginalization.h"
#include "mrio/estimators/window/pose_manifold.h"
#include "mrio/estimators/window/window_options.h"

namespace mrio {

/// One radar scan of a slot, ready for its Doppler factor.
struct WindowScan {
  int radar_id = 0;
  std::vector<DopplerScanFactor::Point> points;
  Eigen::Vector3d omega_m_b = Eigen::Vector3d::Zero();          ///< raw gyro at the scan
  Eigen::Vector3d velocity_offset_b = Eigen::Vector3d::Zero();  ///< v_b(scan) - v_b(slot)
};

/// What a new slot brings: its time, initial guess and measurements.
struct SlotInput {
  Timestamp t = 0;
  NavState guess;                 ///< initial guess (q_wb, p_wb, v_w, biases)
  std::vector<WindowScan> scans;  ///< all points after the sensing-radius filter
  bool is_static = false;
  SlotTerms terms;  ///< the front end's other terms at the slot (MrioEkf::SlotRecord)
  std::optional<Eigen::Quaterniond> ahrs_q_wb;
  EstimatorOutput realtime;  ///< the front end's output of this slot (kept for the output)
  BodyImu imu;               ///< the IMU sample at the slot's time
};

/// A slot that left the window.
struct SmoothedSlot {
  EstimatorOutput output;
};

class SlidingWindow {
 public:
  SlidingWindow(const WindowOptions& options, const Rig& rig);

  bool empty() const { return slots_.empty(); }
  int size() const { return static_cast<int>(slots_.size()); }
  /// Current estimate of the newest slot.
  NavState newest() const;
  /// Appends a slot. `imu` are the body samples after the previous slot's time up to and including
  /// this slot's (ignored for the first slot, which gets a start prior from its guess).
  void addSlot(SlotInput input, const std::vector<BodyImu>& imu);
  /// Solves if enough slots came in since the last solve, then marginalises the slots beyond the
  /// window span; returns those, oldest first.
  std::vector<SmoothedSlot> update();
  /// Final solve; returns every remaining slot.
  std::vector<SmoothedSlot> flush();
  /// One solve of the current window (exposed for tests).
  void solve();
  /// Removes the oldest slot into the prior, and into the trail of slots waiting for their output
  /// (exposed for tests).
  void marginalizeOldest();
  /// The current prior on the oldest slot (empty before the first marginalisation).
  const std::optional<MarginalizationResult>& prior() const { return prior_; }
  /// Solve wall times [s], for the run summary.
  const std::vector<double>& solveTimes() const { return solve_times_; }
  /// Times of the slots whose position became the anchor (WindowOptions::reanchor_position_sigma).
  const std::vector<Timestamp>& reanchorTimes() const { return reanchor_times_; }
  const RunStats& stats() const { return stats_; }
  /// Radar r's rotation correction phi [rad], body frame: R_br = Exp(phi) R_br,configured
  /// (WindowOptions::radar_rotation_sigma > 0; zero otherwise).
  Eigen::Vector3d radarRotation(std::size_t r) const;
  bool calibratesRadars() const { return options_.radar_rotation_sigma.maxCoeff() > 0.0; }
  /// Its standard deviation per axis [rad] as the last prior before flush() held it (the start
  /// prior's before any marginalisation).
  Eigen::Vector3d radarRotationSigma(std::size_t r) const;

  struct Slot {
    std::int64_t id = 0;
    SlotInput in;
    std::array<double, kPoseSize> pose{};
    std::array<double, kSpeedBiasSize> speed_bias{};
    std::array<double, 3> accel_bias_rate{};  ///< [m/s^2/s] used when accel_bias_rate_walk > 0
    std::array<double, 1> baro_offset{};      ///< [m] b_h, used when has_baro
    bool has_baro = false;    ///< has the barometer-offset block (from the slot its reference was taken)
    bool baro_first = false;  ///< the run's first slot with it: carries its start prior
    std::unique_ptr<ImuPreintegration> imu_to_next;       ///< from this slot to the next (keeps its samples)
    Eigen::Vector3d gyro_mean = Eigen::Vector3d::Zero();  ///< raw gyro since the previous slot
    int gyro_count = 0;
    bool first = false;  ///< carries the start-of-run prior
    /// Start of the quiet run ending here: its first slot's time, or for the run's first slot when the
    /// recording starts at rest, where the front end saw the standstill begin.
    Timestamp static_since = 0;
  };
  const std::deque<Slot>& slots() const { return slots_; }

  /// A slot that left the window and waits output_lag_s for its output. Later solves still move the
  /// next slot, and through it this one: its blocks follow the next slot's by the Gauss-Newton
  /// conditional of the terms its marginalisation eliminated (MarginalizationResult::removed_gain),
  /// a Rauch-Tung-Striebel step.
  struct TrailSlot {
    Slot slot;                    ///< its blocks hold the smoothed estimate
    std::vector<double> x0;       ///< its blocks at marginalisation (ambient, concatenated)
    std::vector<double> next_x0;  ///< the next slot's blocks then, and the radar rotations'

    Eigen::MatrixXd gain;  ///< empty: the marginalisation failed, the slot stays as it was
    Eigen::VectorXd step;
    std::optional<Eigen::Vector3d> accel_bias_var;
  };
  const std::deque<TrailSlot>& trail() const { return trail_; }

 private:
  /// Cost functions touching only slot `k` (Doppler, AHRS, standstill, start prior).
  void unaryFactors(std::size_t k, std::vector<std::unique_ptr<ceres::CostFunction>>* costs,
                    std::vector<std::vector<int>>* blocks) const;
  /// Slot k's gyro mean calibrates the bias: inside a standstill, as the front end's
  /// standstill_rate_settle_s / standstill_rate_lookahead_s trim it (the window sees the lookahead).
  bool calibratesGyro(std::size_t k) const;
  void reintegrateIfNeeded(Slot& s);
  bool hasRate() const { return options_.accel_bias_rate_walk > 0.0; }
  /// A factor's parameter block: kind (kPose, kSpeedBias, kRate, kBaro) of slot k (0) or k + 1 (1);
  /// kinds from kRadarRotation on are radar (kind - kRadarRotation)'s rotation, shared by all slots.
  struct BlockRef {
    int slot;
    int kind;
  };
  /// The factors between slots k and k+1: IMU, the bias rate's, the barometer offset's walk.
  void betweenFactors(std::size_t k, std::vector<std::unique_ptr<ceres::CostFunction>>* costs,
                      std::vector<std::vector<BlockRef>>* blocks) const;
  /// A slot's parameter blocks in their fixed order (pose, speed-bias, rate, barometer offset; those
  /// it has), and where each kind sits in that list (-1: absent).
  std::vector<MarginalBlock> blocksOf(Slot& s) const;
  std::array<int, 4> kindPositions(const Slot& s, int offset) const;
  /// The radar rotations as blocks (empty unless calibratesRadars()), after a slot's in the prior.
  std::vector<MarginalBlock> rotationBlocks() const;
  /// Their start priors, while no marginalisation prior carries them.
  void rotationPriors(std::vector<std::unique_ptr<ceres::CostFunction>>* costs) const;
  /// The tangent step of what a trail slot's gain multiplies: the next slot's blocks and the radar
  /// rotations, from their values at its marginalisation.
  Eigen::VectorXd keptTangent(Slot& next, const std::vector<double>& next_x0) const;
  /// solve() and (pass) backSubstitute(), keeping the output continuous (options_.output_blend_s): the
  /// correction of the oldest slot not handed out, once slots before it were, goes into the output offset.
  void solveContinuous(bool pass);
  /// [s] how long a trail slot has waited since the window's oldest slot's time.
  double waited(const TrailSlot& e) const;
  /// Moves the trail's slots after the window's oldest, newest first.
  void backSubstitute();
  /// Hands out the trail's slots older than output_lag_s before the window's oldest (all: every one).
  std::vector<SmoothedSlot> releaseTrail(bool all);
  /// The oldest slot not handed out yet.
  const Slot& firstUnreleased() const { return trail_.empty() ? slots_.front() : trail_.front().slot; }
  /// The output offset decayed to time t (zero without blending).
  Eigen::Vector3d outputOffsetAt(Timestamp t) const;
  EstimatorOutput outputOf(const Slot& s, const Eigen::Vector3d* accel_bias_var) const;
  NavState stateOf(const Slot& s) const;

  WindowOptions options_;
  Rig rig_;
  ImuNoise noise_;
  RowLoss loss_;
  SlotDopplerFactor::Model doppler_model_;
  PoseManifold pose_manifold_;
  std::deque<Slot> slots_;
  std::deque<TrailSlot> trail_;
  /// One block per radar (calibratesRadars()), sized once so the blocks' addresses stay put, and
  /// the mean of their start prior (the configured extrinsic; after a failed marginalisation, the
  /// estimate then).
  std::vector<std::array<double, 3>> radar_rotation_;
  std::vector<std::array<double, 3>> radar_rotation_mean_;
  std::vector<Eigen::Vector3d> radar_rotation_sigma_;  ///< set by flush() from the last prior
  std::optional<MarginalizationResult> prior_;
  std::int64_t next_id_ = 0;
  int new_since_solve_ = 0;
  bool handed_out_ = false;  ///< a slot has left the window
  /// [m] world-frame offset added to handed-out positions, as of output_offset_t_ (decays after).
  Eigen::Vector3d output_offset_ = Eigen::Vector3d::Zero();
  Timestamp output_offset_t_ = 0;
  std::vector<double> solve_times_;
  std::vector<Timestamp> reanchor_times_;
  RunStats stats_;
};

}  // namespace mrio
