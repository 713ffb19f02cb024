#include "mrio/estimators/mapping/radar_map.h"

#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cstdio>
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
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->reserve(points_w_.size());
  for (const auto& x : points_w_) cloud->push_back(pcl::PointXYZ(x.x(), x.y(), x.z()));
  pcl::PointCloud<pcl::PointXYZ> out;
  if (options_.voxel_size > 0.0 && !cloud->empty()) {
    pcl::VoxelGrid<pcl::PointXYZ> grid;
    grid.setInputCloud(cloud);
    const float leaf = static_cast<float>(options_.voxel_size);
    grid.setLeafSize(leaf, leaf, leaf);
    grid.filter(out);
  } else {
    out = *cloud;
  }
  std::vector<Eigen::Vector3f> result;
  result.reserve(out.size());
  for (const auto& q : out) result.emplace_back(q.x, q.y, q.z);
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
