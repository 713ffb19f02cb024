#pragma once
// Radar-only mapping: every scan's inliers registered with the estimated pose, M = T_wb * S_b,
// voxel-downsampled with PCL when written. PCL stays inside the .cc.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "mrio/core/options_visitor.h"
#include "mrio/core/rig.h"

namespace mrio {

struct MapOptions {
  bool enabled = true;
  double voxel_size = 0.10;  ///< [m] <= 0 writes every point
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, MapOptions& o);

class RadarMap {
 public:
  explicit RadarMap(const MapOptions& options) : options_(options) {}
  void add(const Pose3& T_wb, const std::vector<Eigen::Vector3f>& points_b);
  std::size_t rawSize() const { return points_w_.size(); }
  /// Voxel-downsampled copy of the map.
  std::vector<Eigen::Vector3f> downsampled() const;
  /// Binary PCD, downsampled; returns the number of points written. Throws naming the file.
  std::size_t writePcd(const std::string& path) const;

 private:
  MapOptions options_;
  std::vector<Eigen::Vector3f> points_w_;
};

}  // namespace mrio
