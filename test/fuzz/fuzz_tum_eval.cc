// Fuzz target: arbitrary text as a TUM trajectory, then what `mrio eval` computes from it. The
// reader must return poses or throw std::runtime_error naming the line; the metrics, given any
// poses it returns (unsorted, repeated stamps, huge coordinates), must return or throw
// std::invalid_argument, never crash.
#include <cmath>
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>

#include "mrio/core/trajectory.h"
#include "mrio/core/trajectory_metrics.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(bytes), size));
  mrio::Trajectory traj;
  try {
    traj = mrio::readTum(in, "fuzz.tum");
  } catch (const std::runtime_error&) {
    return 0;
  }
  for (const mrio::StampedPose& pose : traj) {
    if (!pose.T_wb.p.allFinite() || std::abs(pose.T_wb.q.norm() - 1.0) > 1e-9) __builtin_trap();
  }
  if (traj.empty()) return 0;
  // The first half as the estimate, the whole as ground truth: overlapping, partly matching stamps.
  const mrio::Trajectory est(traj.begin(), traj.begin() + static_cast<std::ptrdiff_t>((traj.size() + 1) / 2));
  for (const mrio::Alignment alignment :
       {mrio::Alignment::kNone, mrio::Alignment::kOrigin, mrio::Alignment::kSe2, mrio::Alignment::kSe3}) {
    mrio::EvalOptions options;
    options.alignment = alignment;
    try {
      (void)mrio::evaluate(est, traj, options);
      (void)mrio::errorOverDistance(mrio::associate(est, traj, options.max_dt), alignment);
    } catch (const std::invalid_argument&) {
    }
  }
  (void)mrio::closedLoop(traj);
  return 0;
}
