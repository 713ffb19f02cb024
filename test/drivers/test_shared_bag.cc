// The real TI mmWave + ADIS16448 recording in the shared folder (facts: shared/README.md).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>

#include "mrio/drivers/bag_reader.h"

namespace mrio {
namespace {

using ::testing::Contains;
using ::testing::HasSubstr;

const char* kImu = "/sensor_platform/imu";
const char* kRadar = "/ti_mmwave/radar_scan_pcl";
const char* kTrigger = "/sensor_platform/radar_right/trigger";

std::string sharedBag() {
  const char* env = std::getenv("MRIO_SHARED_DIR");
  const std::string dir = env && *env ? env : MRIO_SHARED_DIR_DEFAULT;
  return dir + "/data/ti_mmwave_demo/ti_mmwave_rospkg_demo.bag";
}

#define REQUIRE_SHARED_BAG(path)                                                                      \
  const std::string path = sharedBag();                                                               \
  if (!std::filesystem::exists(path)) {                                                               \
    GTEST_SKIP() << "shared bag " << path << " not found (set MRIO_SHARED_DIR to the shared folder)"; \
  }

TEST(SharedBag, Inventory) {
  REQUIRE_SHARED_BAG(path);
  const BagInventory inv = inspectBag(path);
  ASSERT_NE(inv.find(kImu), nullptr);
  EXPECT_EQ(inv.find(kImu)->datatype, "sensor_msgs/Imu");
  EXPECT_EQ(inv.find(kImu)->message_count, 8270u);
  EXPECT_EQ(inv.find(kImu)->frame_id, "base_link");
  ASSERT_NE(inv.find(kRadar), nullptr);
  EXPECT_EQ(inv.find(kRadar)->datatype, "sensor_msgs/PointCloud2");
  EXPECT_EQ(inv.find(kRadar)->message_count, 412u);
  EXPECT_EQ(inv.find(kRadar)->frame_id, "");
  ASSERT_NE(inv.find(kTrigger), nullptr);
  EXPECT_EQ(inv.find(kTrigger)->datatype, "std_msgs/Header");
  ASSERT_NE(inv.find("/sensor_platform/baro"), nullptr);
  EXPECT_EQ(inv.find("/sensor_platform/baro")->datatype, "sensor_msgs/FluidPressure");
  EXPECT_TRUE(inv.tf_static.empty());
}

TEST(SharedBag, ReadsAllScansPairedWithTriggersInHeaderTimeOrder) {
  REQUIRE_SHARED_BAG(path);
  BagInputConfig cfg;
  cfg.imu_topic = kImu;
  cfg.radars.push_back({kRadar, kTrigger, "", ""});
  const auto start = std::chrono::steady_clock::now();
  BagReader reader(path, cfg);
  std::size_t n_imu = 0, n_scans = 0, min_points = 1000, max_points = 0;
  Timestamp last = std::numeric_limits<Timestamp>::min();
  bool ordered = true, any_orientation = false;
  std::vector<double> dopplers;
  BagMessage m;
  while (reader.next(&m)) {
    Timestamp t = 0;
    if (const auto* imu = std::get_if<ImuSample>(&m)) {
      t = imu->t;
      ++n_imu;
      any_orientation |= imu->has_orientation;
    } else if (const auto* scan = std::get_if<RadarScan>(&m)) {
      t = scan->t;
      ++n_scans;
      EXPECT_EQ(scan->radar_id, 0);
      EXPECT_GT(scan->t, fromSeconds(1.6e9));  // trigger stamps, not the clouds' zero stamps
      min_points = std::min(min_points, scan->points.size());
      max_points = std::max(max_points, scan->points.size());
      for (const RadarPoint& p : scan->points) dopplers.push_back(p.doppler);
    }
    ordered &= t >= last;
    last = t;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << "[ timing ] shared bag read (open + " << n_imu << " imu + " << n_scans
            << " scans): " << seconds << " s\n";
  RecordProperty("read_seconds", std::to_string(seconds));

  EXPECT_TRUE(ordered);
  EXPECT_EQ(n_imu, 8270u);
  EXPECT_EQ(n_scans, 412u);
  EXPECT_EQ(min_points, 19u);
  EXPECT_EQ(max_points, 87u);
  EXPECT_FALSE(any_orientation);  // the ADIS16448 bag has an all-zero orientation
  const RunStats& stats = reader.stats();
  for (const auto& [key, value] : stats.counters()) std::cout << "  stat " << key << " = " << value << "\n";
  EXPECT_EQ(stats.counter("imu"), 8270);
  EXPECT_EQ(stats.counter("radar0/scans"), 412);
  EXPECT_EQ(stats.counter("radar0/unpaired_scans"), 0);
  EXPECT_LE(stats.counter("radar0/unpaired_triggers"), 1);  // 413 triggers for 412 scans
  EXPECT_EQ(stats.counter("radar0/nan_points"), 0);
  EXPECT_EQ(stats.counter("imu/late_dropped"), 0);
  EXPECT_EQ(stats.counter("radar0/late_dropped"), 0);
  EXPECT_EQ(static_cast<std::size_t>(stats.counter("radar0/points")), dopplers.size());
  EXPECT_NEAR(reader.durationSeconds(), 8270 / 204.75, 1.0);

  // Doppler is quantised in ~0.1249 m/s steps and about half of the points are exactly 0.
  double step = 1e9;
  std::size_t zeros = 0;
  for (double d : dopplers) {
    if (d == 0.0)
      ++zeros;
    else
      step = std::min(step, std::abs(d));
  }
  EXPECT_NEAR(step, 0.1249, 0.0005);
  for (double d : dopplers) ASSERT_NEAR(d / step, std::round(d / step), 0.01) << d;
  EXPECT_NEAR(static_cast<double>(zeros) / static_cast<double>(dopplers.size()), 0.48, 0.03);
}

TEST(SharedBag, BarometerReadingsComeWithTheImuInTimeOrder) {
  REQUIRE_SHARED_BAG(path);
  BagInputConfig cfg;
  cfg.imu_topic = kImu;
  cfg.pressure_topic = "/sensor_platform/baro";
  BagReader reader(path, cfg);
  std::size_t n = 0;
  double lo = 1e9, hi = 0.0;
  Timestamp last = std::numeric_limits<Timestamp>::min();
  bool ordered = true;
  BagMessage m;
  while (reader.next(&m)) {
    Timestamp t = 0;
    if (const auto* imu = std::get_if<ImuSample>(&m)) {
      t = imu->t;
    } else if (const auto* p = std::get_if<PressureSample>(&m)) {
      t = p->t;
      ++n;
      lo = std::min(lo, p->pressure_pa);
      hi = std::max(hi, p->pressure_pa);
      EXPECT_EQ(p->variance_pa2, 0.0);  // the driver reports no variance
    }
    ordered &= t >= last;
    last = t;
  }
  EXPECT_TRUE(ordered);
  // ~51 Hz over the 40.4 s: 2057 readings of 100146..100218 Pa (~95 m above the standard sea
  // level; 2 Pa steps, ~0.9 m of noise, while the hand-held loop stays within a metre).
  EXPECT_EQ(n, 2057u);
  EXPECT_EQ(reader.stats().counter("pressure"), 2057);
  EXPECT_GT(lo, 100100.0);
  EXPECT_LT(hi, 100260.0);
}

TEST(SharedBag, ZeroConfigDiscoveryFindsImuRadarAndTrigger) {
  REQUIRE_SHARED_BAG(path);
  std::vector<std::string> notes;
  BagInputConfig in;
  in.ground_truth_topic = "auto";
  const BagInputConfig cfg = resolveInput(inspectBag(path), in, &notes);
  EXPECT_EQ(cfg.imu_topic, kImu);
  ASSERT_EQ(cfg.radars.size(), 1u);
  EXPECT_EQ(cfg.radars[0].topic, kRadar);
  EXPECT_EQ(cfg.radars[0].trigger_topic, kTrigger);
  EXPECT_EQ(cfg.radars[0].doppler_field, "velocity");
  EXPECT_EQ(cfg.ground_truth_topic, "");
  EXPECT_THAT(notes, Contains("imu: /sensor_platform/imu (sensor_msgs/Imu, 8270 msgs, frame base_link)"));
  EXPECT_THAT(notes, Contains(HasSubstr("radar0: /ti_mmwave/radar_scan_pcl")));
  EXPECT_THAT(notes, Contains(HasSubstr("radar0 trigger: /sensor_platform/radar_right/trigger")));
  EXPECT_THAT(notes, Contains(HasSubstr("ground truth: none")));
  for (const std::string& n : notes) std::cout << "  note: " << n << "\n";
}

}  // namespace
}  // namespace mrio
