#pragma once
// Groups the scans of all radars into time slots for one joint ego-velocity solve. Radars run
// asynchronously (per-radar phase offsets), so a slot spans up to one radar cycle; each scan keeps
// the filter's prediction of the body velocity and rate at its own time, which lets the solve refer
// every Doppler to one reference time (motion compensation inside the slot).
#include <Eigen/Core>
#include <algorithm>
#include <optional>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/types.h"
#include "mrio/estimators/ego_velocity/ego_velocity.h"

namespace mrio {

class RadarSlotAssembler {
 public:
  /// `window_s`: the longest span of one slot; `radar_count`: a slot with one scan of every radar
  /// is complete at once.
  RadarSlotAssembler(double window_s, int radar_count)
      : window_(fromSeconds(window_s)), radar_count_(radar_count) {}

  /// True when the pending slot must be solved before `scan` joins (too late, or its radar is
  /// already in the slot).
  bool closesBefore(const RadarScan& scan) const;
  /// True when the pending slot is due at time t (window elapsed or every radar present).
  bool dueAt(Timestamp t) const;
  /// Adds a scan with the filter's predicted body velocity and bias-corrected rate at its time.
  void add(const RadarScan& scan, const Eigen::Vector3d& v_b_predicted, const Eigen::Vector3d& omega_b);
  bool empty() const { return scans_.empty(); }
  Timestamp firstTime() const { return scans_.front().t; }
  /// The slot as solver input referred to the current prediction `v_b_now`; clears the slot.
  std::vector<SlotScan> take(const Eigen::Vector3d& v_b_now, std::vector<RadarScan>* storage);

 private:
  Timestamp window_;
  int radar_count_;
  std::vector<RadarScan> scans_;
  std::vector<Eigen::Vector3d> v_pred_, omega_;
};

/// Static clutter removal drops every point slower than zero_doppler_abs, so a slot in which at
/// least `min_radars` radars reported and the solve kept fewer than `min_points` says v_b = 0 to
/// within zero_doppler_abs plus the largest lever-arm speed |omega x p_br|: that sigma, or nullopt
/// when the slot is no such slot (min_radars <= 0: never). Whether silence means "stopped" or
/// "blind while driving" is the caller's test against its own velocity.
std::optional<double> silentSlotSigma(const std::vector<SlotScan>& scans, int solved_points, const Rig& rig,
                                      int min_radars, int min_points, double zero_doppler_abs);

/// Some drivers publish nothing, not an empty cloud, when clutter removal leaves no point (a robot
/// at rest). Once no radar has reported for `after_periods` radar periods, due() stands in one empty
/// scan per radar per period, as such a driver would have sent, so a standstill is still seen. The
/// period is a high quantile of recent per-radar intervals up to 1 s: a startup burst or sub-frames
/// cannot shrink it for good, silences do not stretch it. Never backdated: after a long silence one set, at
/// the current time. after_periods <= 0: never.
class MissingScanFiller {
 public:
  MissingScanFiller(double after_periods, int radar_count)
      : after_periods_(after_periods), last_per_radar_(static_cast<std::size_t>(radar_count), 0) {}
  /// A scan the driver did send.
  void onScan(const RadarScan& scan);
  /// The empty scans due by time t, oldest first.
  std::vector<RadarScan> due(Timestamp t);
  /// Nothing is due for the time up to t (e.g. across an IMU gap, where no standstill is known).
  void skipTo(Timestamp t) { last_filled_ = std::max(last_filled_, t); }
  double periodSeconds() const { return period_s_; }

 private:
  static constexpr std::size_t kIntervals = 32;
  double after_periods_;
  std::vector<Timestamp> last_per_radar_;
  std::vector<double> intervals_s_;  ///< the latest kIntervals per-radar intervals (ring)
  std::size_t next_interval_ = 0;
  double period_s_ = 0.0;  ///< 90th percentile of intervals_s_; 0: unknown yet
  Timestamp last_real_ = 0, last_filled_ = 0;
};

}  // namespace mrio
