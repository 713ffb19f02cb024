#include "mrio/estimators/common/radar_slot.h"

#include <algorithm>

namespace mrio {

bool RadarSlotAssembler::closesBefore(const RadarScan& scan) const {
  if (scans_.empty()) return false;
  if (scan.t > scans_.front().t + window_) return true;
  return std::any_of(scans_.begin(), scans_.end(),
                     [&](const RadarScan& s) { return s.radar_id == scan.radar_id; });
}

bool RadarSlotAssembler::dueAt(Timestamp t) const {
  if (scans_.empty()) return false;
  return t > scans_.front().t + window_ || static_cast<int>(scans_.size()) >= radar_count_;
}

void RadarSlotAssembler::add(const RadarScan& scan, const Eigen::Vector3d& v_b_predicted,
                             const Eigen::Vector3d& omega_b) {
  scans_.push_back(scan);
  v_pred_.push_back(v_b_predicted);
  omega_.push_back(omega_b);
}

std::vector<SlotScan> RadarSlotAssembler::take(const Eigen::Vector3d& v_b_now,
                                               std::vector<RadarScan>* storage) {
  storage->swap(scans_);
  scans_.clear();
  std::vector<SlotScan> out;
  out.reserve(storage->size());
  for (std::size_t i = 0; i < storage->size(); ++i)
    out.push_back({&(*storage)[i], omega_[i], v_pred_[i] - v_b_now});
  v_pred_.clear();
  omega_.clear();
  return out;
}

}  // namespace mrio
