// rosbag's encryptor plugin loader is not thread safe: bags are opened and destroyed under a lock,
// so parallel runs (mrio compare) work, and a failed open must not leave that lock held.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "common/shared_data.h"
#include "mrio/drivers/bag_reader.h"

namespace mrio {
namespace {

TEST(ParallelBags, FailedOpensDoNotHoldTheLock) {
  for (int i = 0; i < 3; ++i) EXPECT_THROW(inspectBag("/nonexistent/mrio.bag"), std::runtime_error);
  const std::string not_a_bag = test::sourceFile("CMakeLists.txt");
  for (int i = 0; i < 3; ++i) EXPECT_THROW(inspectBag(not_a_bag), std::runtime_error);
}

TEST(ParallelBags, ReadsTheSharedBagFromFourThreads) {
  MRIO_SKIP_WITHOUT(test::demoBag());
  BagInputConfig cfg;
  cfg.imu_topic = "/sensor_platform/imu";
  cfg.radars.push_back({"/ti_mmwave/radar_scan_pcl", "/sensor_platform/radar_right/trigger", "", "", 0});
  std::atomic<int> scans{0}, imus{0};
  std::vector<std::thread> threads;
  for (int k = 0; k < 4; ++k)
    threads.emplace_back([&]() {
      const BagInventory inv = inspectBag(test::demoBag());
      BagReader reader(test::demoBag(), resolveInput(inv, cfg, nullptr));
      BagMessage m;
      while (reader.next(&m)) {
        if (std::holds_alternative<RadarScan>(m)) ++scans;
        if (std::holds_alternative<ImuSample>(m)) ++imus;
      }
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(scans.load(), 4 * 412);
  EXPECT_EQ(imus.load(), 4 * 8270);
}

}  // namespace
}  // namespace mrio
