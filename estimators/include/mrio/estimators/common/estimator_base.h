#pragma once
// What every estimator keeps the same way: the output queue, its run statistics and notes.
#include <string>
#include <vector>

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
};

}  // namespace mrio
