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

void MissingScanFiller::onScan(const RadarScan& scan) {
  if (scan.radar_id < 0 || scan.radar_id >= static_cast<int>(last_per_radar_.size())) return;
  Timestamp& last = last_per_radar_[static_cast<std::size_t>(scan.radar_id)];
  const double dt = last != 0 && scan.t > last ? toSeconds(scan.t - last) : 0.0;
  // Radars frame at 5 Hz or faster: a longer gap was a silence, not a frame interval.
  constexpr double kMaxFrameIntervalS = 1.0;
  if (dt > 0.0 && dt <= kMaxFrameIntervalS) {
    if (intervals_s_.size() < kIntervals) {
      intervals_s_.push_back(dt);
    } else {
      intervals_s_[next_interval_] = dt;
      next_interval_ = (next_interval_ + 1) % kIntervals;
    }
    std::vector<double> sorted = intervals_s_;
    const std::size_t q = (sorted.size() * 9) / 10;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(q), sorted.end());
    period_s_ = sorted[q];
  }
  last = scan.t;
  last_real_ = std::max(last_real_, scan.t);
  last_filled_ = std::max(last_filled_, last_real_);
}

std::vector<RadarScan> MissingScanFiller::due(Timestamp t) {
  std::vector<RadarScan> out;
  if (after_periods_ <= 0.0 || period_s_ <= 0.0 || last_real_ == 0) return out;
  // Silent for long enough since the last real scan: from then on, one set per period.
  if (t - last_real_ < fromSeconds(after_periods_ * period_s_)) return out;
  const Timestamp period = fromSeconds(period_s_);
  last_filled_ = std::max(last_filled_, t - period);  // no backdated burst
  for (Timestamp ts = last_filled_ + period; ts <= t; ts += period) {
    for (std::size_t j = 0; j < last_per_radar_.size(); ++j) {
      RadarScan empty;
      empty.t = ts;
      empty.radar_id = static_cast<int>(j);
      out.push_back(std::move(empty));
    }
    last_filled_ = ts;
  }
  return out;
}

std::optional<double> silentSlotSigma(const std::vector<SlotScan>& scans, int solved_points, const Rig& rig,
                                      int min_radars, int min_points, double zero_doppler_abs) {
  if (min_radars <= 0 || solved_points >= min_points) return std::nullopt;
  std::vector<int> radars;
  double lever_speed = 0.0;
  for (const SlotScan& s : scans) {
    const int id = s.scan->radar_id;
    if (std::find(radars.begin(), radars.end(), id) == radars.end()) radars.push_back(id);
    lever_speed =
        std::max(lever_speed, s.omega_b.cross(rig.radars[static_cast<std::size_t>(id)].T_br.p).norm());
  }
  if (static_cast<int>(radars.size()) < min_radars) return std::nullopt;
  return zero_doppler_abs + lever_speed;
}

}  // namespace mrio
