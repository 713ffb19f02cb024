// Radar map: registration with the pose, voxel downsampling, PCD output read back.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/temp_dir.h"
#include "mrio/core/so3.h"
#include "mrio/estimators/mapping/radar_map.h"

namespace mrio {
namespace {

Pose3 pose(double x, double y, double z, double roll, double pitch, double yaw) {
  Pose3 T;
  T.p = {x, y, z};
  T.q = Eigen::Quaterniond(rotationFromRpy(roll, pitch, yaw));
  return T;
}

// A PCD file as written: header fields by keyword, and the point data.
struct Pcd {
  std::map<std::string, std::string> header;
  std::vector<Eigen::Vector3f> points;
};

Pcd readPcd(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  Pcd pcd;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    std::string rest;
    std::getline(ls, rest);
    if (!rest.empty() && rest[0] == ' ') rest.erase(0, 1);
    pcd.header[key] = rest;
    if (key == "DATA") break;
  }
  const std::size_t n = std::stoul(pcd.header.at("POINTS"));
  const std::string data = pcd.header.at("DATA");
  // Point layout from the header: FIELDS / SIZE / COUNT, x y z among them.
  std::istringstream fields(pcd.header.at("FIELDS")), sizes(pcd.header.at("SIZE")),
      counts(pcd.header.at("COUNT"));
  std::vector<std::string> names;
  std::vector<int> offsets;
  int stride = 0;
  for (std::string f; fields >> f;) {
    int size = 0, count = 0;
    sizes >> size;
    counts >> count;
    names.push_back(f);
    offsets.push_back(stride);
    stride += size * count;
  }
  auto offsetOf = [&](const std::string& f) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == f) return offsets[i];
    throw std::runtime_error(path + ": no field " + f);
  };
  if (data == "binary") {
    std::vector<char> buf(n * static_cast<std::size_t>(stride));
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (static_cast<std::size_t>(in.gcount()) != buf.size()) throw std::runtime_error(path + ": short data");
    const int ox = offsetOf("x"), oy = offsetOf("y"), oz = offsetOf("z");
    for (std::size_t i = 0; i < n; ++i) {
      Eigen::Vector3f p;
      std::memcpy(&p.x(), &buf[i * stride + ox], 4);
      std::memcpy(&p.y(), &buf[i * stride + oy], 4);
      std::memcpy(&p.z(), &buf[i * stride + oz], 4);
      pcd.points.push_back(p);
    }
    in.peek();
    if (!in.eof()) throw std::runtime_error(path + ": trailing bytes after the points");
  } else if (data == "ascii") {
    for (std::size_t i = 0; i < n; ++i) {
      Eigen::Vector3f p;
      in >> p.x() >> p.y() >> p.z();
      pcd.points.push_back(p);
    }
  } else {
    throw std::runtime_error(path + ": unexpected DATA " + data);
  }
  return pcd;
}

// Points are registered as T_wb * p_b: rotation first, then translation (p_b + p would be off by the
// rotation, R^T by twice the angle).
TEST(RadarMap, RegistersPointsWithThePose) {
  MapOptions o;
  o.voxel_size = 0.0;  // every point
  RadarMap map(o);
  const Pose3 T1 = pose(10.0, -5.0, 1.0, 0.1, -0.2, 1.3), T2 = pose(-3.0, 2.0, 0.0, 0.0, 0.0, -2.0);
  const std::vector<Eigen::Vector3f> pts = {{1.0f, 0.0f, 0.0f}, {0.0f, 2.0f, 0.5f}, {-3.0f, 1.0f, 2.0f}};
  map.add(T1, pts);
  map.add(T2, {pts[0]});
  EXPECT_EQ(map.rawSize(), 4u);
  const std::vector<Eigen::Vector3f> out = map.downsampled();
  ASSERT_EQ(out.size(), 4u);
  for (std::size_t i = 0; i < 3; ++i) {
    const Eigen::Vector3d expected = T1 * pts[i].cast<double>();
    EXPECT_LT((out[i].cast<double>() - expected).norm(), 1e-5) << "point " << i;
  }
  EXPECT_LT((out[3].cast<double>() - T2 * pts[0].cast<double>()).norm(), 1e-5);
}

// Voxel grid at 0.1 m: 50 points jittered by +-2 cm around (0.05, 0.05, 0.05) and 30 around
// (1.05, 0.05, 0.05) lie in two voxels (boundaries at multiples of 0.1), so two points come out, each
// the centroid of its cluster.
TEST(RadarMap, VoxelDownsamplesToCentroids) {
  MapOptions o;
  o.voxel_size = 0.1;
  RadarMap map(o);
  std::vector<Eigen::Vector3f> pts;
  Eigen::Vector3d sum_a = Eigen::Vector3d::Zero(), sum_b = Eigen::Vector3d::Zero();
  for (int i = 0; i < 80; ++i) {
    const float j = 0.02f * std::sin(1.7f * i), k = 0.02f * std::cos(2.3f * i),
                l = 0.02f * std::sin(0.9f * i + 1.0f);
    const Eigen::Vector3f p =
        (i < 50 ? Eigen::Vector3f(0.05f, 0.05f, 0.05f) : Eigen::Vector3f(1.05f, 0.05f, 0.05f)) +
        Eigen::Vector3f(j, k, l);
    pts.push_back(p);
    (i < 50 ? sum_a : sum_b) += p.cast<double>();
  }
  map.add(Pose3{}, pts);
  std::vector<Eigen::Vector3f> out = map.downsampled();
  ASSERT_EQ(out.size(), 2u);
  if (out[0].x() > out[1].x()) std::swap(out[0], out[1]);
  EXPECT_LT((out[0].cast<double>() - sum_a / 50.0).norm(), 1e-5);
  EXPECT_LT((out[1].cast<double>() - sum_b / 30.0).norm(), 1e-5);
  EXPECT_EQ(map.rawSize(), 80u);
}

// A long run's map: its bounding box at 0.05 m voxels (2 km x 1 km x 100 m) has more voxels than
// 32-bit indices hold, where PCL's VoxelGrid alone returns the cloud unfiltered (with a warning).
// Two points in each voxel along a 2 km line, and one lone point at each far corner: every voxel
// comes out once.
TEST(RadarMap, VoxelDownsamplesAMapTooLargeForOneVoxelGrid) {
  MapOptions o;
  o.voxel_size = 0.05;
  RadarMap map(o);
  std::vector<Eigen::Vector3f> pts;
  constexpr int kVoxels = 40000;
  for (int i = 0; i < kVoxels; ++i)
    for (const float f : {0.0125f, 0.0375f}) pts.emplace_back(0.05f * i + f, 0.025f, 0.025f);
  pts.emplace_back(0.025f, 1000.025f, 0.025f);
  pts.emplace_back(0.025f, 0.025f, 100.025f);
  map.add(Pose3{}, pts);
  const std::vector<Eigen::Vector3f> out = map.downsampled();
  EXPECT_EQ(map.rawSize(), 2u * kVoxels + 2u);
  EXPECT_EQ(out.size(), static_cast<std::size_t>(kVoxels) + 2u);
}

TEST(RadarMap, DisabledMapKeepsNothing) {
  MapOptions o;
  o.enabled = false;
  RadarMap map(o);
  map.add(Pose3{}, {{1.0f, 2.0f, 3.0f}});
  EXPECT_EQ(map.rawSize(), 0u);
  EXPECT_TRUE(map.downsampled().empty());
  EXPECT_EQ(MapOptions{}.validate(), "");
  MapOptions bad;
  bad.voxel_size = -1.0;
  EXPECT_NE(bad.validate().find("voxel_size"), std::string::npos);
}

// writePcd: a readable file whose header announces as many points as it returns and holds, equal to
// the downsampled map.
TEST(RadarMap, WritePcdReadsBackWithTheExpectedPointCount) {
  MapOptions o;
  o.voxel_size = 0.5;
  RadarMap map(o);
  // A 10 x 10 x 2 grid of points 1 m apart, seen from two poses (each point twice, once per pose,
  // registered to the same world position): 200 voxels with two points each.
  std::vector<Eigen::Vector3f> grid_w;
  for (int x = 0; x < 10; ++x)
    for (int y = 0; y < 10; ++y)
      for (int z = 0; z < 2; ++z) grid_w.emplace_back(x + 0.25f, y + 0.25f, z + 0.25f);
  for (const Pose3& T : {pose(1.0, 2.0, 0.0, 0.0, 0.0, 0.5), pose(-4.0, 0.0, 0.3, 0.05, 0.0, -1.0)}) {
    std::vector<Eigen::Vector3f> pts_b;
    const Pose3 T_bw = T.inverse();
    for (const Eigen::Vector3f& p : grid_w) pts_b.push_back((T_bw * p.cast<double>()).cast<float>());
    map.add(T, pts_b);
  }
  EXPECT_EQ(map.rawSize(), 400u);
  const std::string path = test::testFilePath("map.pcd");
  const std::size_t written = map.writePcd(path);
  EXPECT_EQ(written, 200u);
  const Pcd pcd = readPcd(path);
  EXPECT_EQ(pcd.header.at("POINTS"), "200");
  EXPECT_EQ(pcd.header.at("WIDTH"), "200");
  EXPECT_EQ(pcd.header.at("HEIGHT"), "1");
  EXPECT_EQ(pcd.header.at("DATA"), "binary");
  ASSERT_EQ(pcd.points.size(), written);
  // Every written point is one of the grid points (the centroid of its two registrations).
  for (const Eigen::Vector3f& p : pcd.points) {
    const Eigen::Vector3f nearest(std::round(p.x() - 0.25f) + 0.25f, std::round(p.y() - 0.25f) + 0.25f,
                                  std::round(p.z() - 0.25f) + 0.25f);
    EXPECT_LT((p - nearest).norm(), 1e-4) << p.transpose();
  }
}

TEST(RadarMap, WritePcdOfAnEmptyMap) {
  RadarMap map{MapOptions{}};
  const std::string path = test::testFilePath("empty.pcd");
  EXPECT_EQ(map.writePcd(path), 0u);
  const Pcd pcd = readPcd(path);
  EXPECT_EQ(pcd.header.at("POINTS"), "0");
  EXPECT_TRUE(pcd.points.empty());
  // Nor can an empty map be written where there is no directory.
  EXPECT_THROW(map.writePcd("/nonexistent_dir_mrio/empty.pcd"), std::runtime_error);
}

// radar_map.h: "Throws naming the file." PCL throws its own IOException ("[pcl::PCDWriter::writeBinary]
// Error during open!") instead of returning an error code, and it escapes writePcd without the path.
TEST(RadarMap, WritePcdToAnUnwritablePathNamesTheFile) {
  RadarMap map{MapOptions{}};
  map.add(Pose3{}, {{1.0f, 1.0f, 1.0f}});
  const std::string bad = "/nonexistent_dir_mrio/map.pcd";
  try {
    map.writePcd(bad);
    ADD_FAILURE() << "no throw";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mrio
