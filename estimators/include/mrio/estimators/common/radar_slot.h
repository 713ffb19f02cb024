#pragma once
// Groups the scans of all radars into time slots for one joint ego-velocity solve. Radars run
// asynchronously (per-radar phase offsets), so a slot spans up to one radar cycle; each scan keeps
// the filter's prediction of the body velocity and rate at its own time, which lets the solve refer
// every Doppler to one reference time (motion compensation inside the slot).
#include <Eigen/Core>
#include <vector>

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

}  // namespace mrio
