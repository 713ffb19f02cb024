#pragma once
#include <iosfwd>
#include <string>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/time.h"

namespace mrio {

struct StampedPose {
  Timestamp t = 0;
  Pose3 T_wb;
};
using Trajectory = std::vector<StampedPose>;

/// TUM format: `t x y z qx qy qz qw` per line, t in seconds; '#' starts a comment.
/// Throws std::runtime_error naming the file and line on malformed input.
Trajectory readTum(const std::string& path);
/// The same from a stream; `name` stands for the file in error messages.
Trajectory readTum(std::istream& in, const std::string& name);
void writeTum(const std::string& path, const Trajectory& trajectory);
std::string tumLine(const StampedPose& pose);

}  // namespace mrio
