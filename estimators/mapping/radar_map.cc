#include "mrio/estimators/mapping/radar_map.h"

#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <stdexcept>

namespace mrio {

void visitOptions(OptionsVisitor& v, MapOptions& o) {
  v.field("enabled", o.enabled);
  v.field("voxel_size", o.voxel_size);
}

std::string MapOptions::validate() const { return voxel_size < 0.0 ? "map.voxel_size must be >= 0" : ""; }

void RadarMap::add(const Pose3& T_wb, const std::vector<Eigen::Vector3f>& points_b) {
  if (!options_.enabled) return;
  const Eigen::Matrix3f R = T_wb.R().cast<float>();
  const Eigen::Vector3f p = T_wb.p.cast<float>();
  for (const Eigen::Vector3f& x : points_b) points_w_.push_back(R * x + p);
}

std::vector<Eigen::Vector3f> RadarMap::downsampled() const {
  if (!(options_.voxel_size > 0.0) || points_w_.empty()) return points_w_;
  std::vector<Eigen::Vector3f> result;
  // PCL's VoxelGrid indexes voxels with 32-bit integers over the cloud's bounding box and, where they
  // would overflow (a 1 km run at 0.1 m voxels), returns the cloud unfiltered. Its voxels sit on a
  // global grid (multiples of the leaf), so tiles of kTile^3 voxels on that grid filter the same.
  constexpr double kTile = 1024.0;
  const double tile = options_.voxel_size * kTile;
  std::map<std::array<long long, 3>, pcl::PointCloud<pcl::PointXYZ>::Ptr> tiles;
  for (const Eigen::Vector3f& x : points_w_) {
    if (!x.allFinite()) continue;
    const std::array<long long, 3> key = {static_cast<long long>(std::floor(x.x() / tile)),
                                          static_cast<long long>(std::floor(x.y() / tile)),
                                          static_cast<long long>(std::floor(x.z() / tile))};
    auto& cloud = tiles[key];
    if (!cloud) cloud.reset(new pcl::PointCloud<pcl::PointXYZ>);
    cloud->push_back(pcl::PointXYZ(x.x(), x.y(), x.z()));
  }
  const float leaf = static_cast<float>(options_.voxel_size);
  for (const auto& [key, cloud] : tiles) {
    pcl::VoxelGrid<pcl::PointXYZ> grid;
    grid.setInputCloud(cloud);
    grid.setLeafSize(leaf, leaf, leaf);
    pcl::PointCloud<pcl::PointXYZ> out;
    grid.filter(out);
    for (const auto& q : out) result.emplace_back(q.x, q.y, q.z);
  }
  return result;
}

std::size_t RadarMap::writePcd(const std::string& path) const {
  pcl::PointCloud<pcl::PointXYZ> cloud;
  for (const auto& x : downsampled()) cloud.push_back(pcl::PointXYZ(x.x(), x.y(), x.z()));
  cloud.width = static_cast<std::uint32_t>(cloud.size());
  cloud.height = 1;
  if (cloud.empty()) {
    // PCL refuses to write an empty cloud; an empty map is still a valid result.
    FILE* f = std::fopen(path.c_str(), "w");
    if (!f) throw std::runtime_error(path + ": cannot write the map");
    std::fprintf(
        f,
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
        "COUNT 1 1 1\nWIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n");
    std::fclose(f);
    return 0;
  }
  try {
    if (pcl::io::savePCDFileBinary(path, cloud) != 0) throw std::runtime_error("PCL reported an error");
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot write the map: " + e.what());
  }
  return cloud.size();
}

}  // namespace mrio
