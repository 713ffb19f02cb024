#pragma once
// What every estimator keeps the same way: the output queue, its run statistics and notes.
#include <string>
#include <vector>

#include "mrio/estimators/ego_velocity/ego_velocity.h"
#include "mrio/estimators/estimator.h"

namespace mrio {

class EstimatorBase : public Estimator {
 public:
  std::vector<EstimatorOutput> takeOutputs() override {
    std::vector<EstimatorOutput> out;
    out.swap(outputs_);
    return out;
  }
  const RunStats& stats() const override { return stats_; }
  std::vector<std::string> notes() const override { return notes_; }

 protected:
  std::vector<EstimatorOutput> outputs_;
  RunStats stats_;
  std::vector<std::string> notes_;

  /// Queues `state` with the slot's radar ego-velocity and its inliers (for the map).
  void emitSlotOutput(NavState state, EgoVelocityResult&& ego) {
    EstimatorOutput out;
    out.state = std::move(state);
    out.state.has_radar_velocity = ego.ok();
    out.state.radar_velocity_b = ego.v_b;
    out.state.radar_velocity_cov = ego.cov;
    out.inliers_b = std::move(ego.inliers_b);
    outputs_.push_back(std::move(out));
  }
};

}  // namespace mrio
