// Small bags written with BagWriter (or raw rosbag for malformed messages) and read back.
#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <rosbag/bag.h>
#include <sensor_msgs/FluidPressure.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/PointCloud2.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <iterator>
#include <limits>
#include <random>
#include <set>

#include "common/temp_dir.h"
#include "mrio/drivers/bag_reader.h"
#include "mrio/drivers/bag_writer.h"

namespace mrio {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::Contains;
using ::testing::HasSubstr;

using TempDir = test::TempDir;

Timestamp sec(double s) { return fromSeconds(s); }

Timestamp stampOf(const BagMessage& m) {
  if (const auto* imu = std::get_if<ImuSample>(&m)) return imu->t;
  if (const auto* scan = std::get_if<RadarScan>(&m)) return scan->t;
  if (const auto* pressure = std::get_if<PressureSample>(&m)) return pressure->t;
  return std::get<GroundTruthPose>(m).pose.t;
}

std::vector<BagMessage> readAll(const std::string& path, const BagInputConfig& config,
                                RunStats* stats = nullptr) {
  BagReader reader(path, config);
  std::vector<BagMessage> out;
  BagMessage m;
  while (reader.next(&m)) out.push_back(m);
  if (stats) *stats = reader.stats();
  return out;
}

template <typename T>
std::vector<T> only(const std::vector<BagMessage>& messages) {
  std::vector<T> out;
  for (const BagMessage& m : messages) {
    if (const auto* v = std::get_if<T>(&m)) out.push_back(*v);
  }
  return out;
}

bool monotonic(const std::vector<BagMessage>& messages) {
  for (std::size_t i = 1; i < messages.size(); ++i) {
    if (stampOf(messages[i]) < stampOf(messages[i - 1])) return false;
  }
  return true;
}

std::vector<RadarPoint> makePoints(int n, int scan) {
  std::vector<RadarPoint> pts;
  for (int k = 0; k < n; ++k) {
    RadarPoint p;
    p.p_r = {1.0 + k, -0.5 * k, 0.25 + scan};
    p.doppler = 0.1 * (k - n / 2) + 0.01 * scan;  // not exact in float32
    p.intensity = 10.0 + k;
    pts.push_back(p);
  }
  return pts;
}

ImuSample imuAt(Timestamp t) {
  ImuSample s;
  s.t = t;
  s.accel_i = {0.1, -0.2, 9.8};
  s.gyro_i = {0.01, 0.02, -0.03};
  return s;
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

// ---------- layouts ----------

struct LayoutCase {
  const char* name;
  CloudLayout layout;
};

TEST(BagRoundTrip, CloudLayoutsDecodeToTheWrittenPoints) {
  std::vector<LayoutCase> cases;
  cases.push_back({"default", {}});
  CloudLayout l;
  l.doppler_as_float64 = true;
  cases.push_back({"float64 doppler", l});
  l = {};
  l.doppler_field = "doppler";
  cases.push_back({"field named doppler", l});
  l = {};
  l.intensity_field = "";
  cases.push_back({"no intensity", l});
  l = {};
  l.point_step = 40;
  cases.push_back({"point_step 40", l});
  l = {};
  l.big_endian = true;
  cases.push_back({"big-endian", l});
  l = {};
  l.big_endian = true;
  l.doppler_as_float64 = true;
  l.doppler_field = "v_doppler_mps";
  l.intensity_field = "snr";
  l.point_step = 48;
  cases.push_back({"big-endian float64 v_doppler_mps snr step 48", l});

  for (const LayoutCase& c : cases) {
    SCOPED_TRACE(c.name);
    TempDir dir;
    const std::string path = dir.file("layout.bag");
    {
      BagWriter w(path);
      for (int i = 0; i < 20; ++i) w.writeImu("/imu", "imu_link", imuAt(sec(100.0 + 0.01 * i)), i);
      for (int s = 0; s < 3; ++s)
        w.writeCloud("/radar", "radar", sec(100.02 + 0.05 * s), makePoints(5 + s, s), c.layout, s);
      w.close();
    }
    std::vector<std::string> notes;
    const BagInputConfig cfg = resolveInput(inspectBag(path), {}, &notes);
    ASSERT_EQ(cfg.radars.size(), 1u);
    EXPECT_EQ(cfg.radars[0].doppler_field, c.layout.doppler_field);
    RunStats stats;
    const auto scans = only<RadarScan>(readAll(path, cfg, &stats));
    ASSERT_EQ(scans.size(), 3u);
    for (int s = 0; s < 3; ++s) {
      const auto expected = makePoints(5 + s, s);
      EXPECT_EQ(scans[s].t, sec(100.02 + 0.05 * s));
      EXPECT_EQ(scans[s].radar_id, 0);
      ASSERT_EQ(scans[s].points.size(), expected.size());
      for (std::size_t k = 0; k < expected.size(); ++k) {
        const RadarPoint& got = scans[s].points[k];
        EXPECT_EQ(got.p_r.x(), static_cast<double>(static_cast<float>(expected[k].p_r.x())));
        EXPECT_EQ(got.p_r.y(), static_cast<double>(static_cast<float>(expected[k].p_r.y())));
        EXPECT_EQ(got.p_r.z(), static_cast<double>(static_cast<float>(expected[k].p_r.z())));
        const double doppler = c.layout.doppler_as_float64
                                   ? expected[k].doppler
                                   : static_cast<double>(static_cast<float>(expected[k].doppler));
        EXPECT_EQ(got.doppler, doppler);
        EXPECT_EQ(got.intensity, c.layout.intensity_field.empty() ? 0.0 : expected[k].intensity);
      }
      // Without an intensity field the zeros are no measurement: the scan says so.
      EXPECT_EQ(scans[s].has_intensity, !c.layout.intensity_field.empty());
    }
    EXPECT_EQ(stats.counter("radar0/scans"), 3);
    EXPECT_EQ(stats.counter("radar0/points"), 5 + 6 + 7);
    EXPECT_EQ(stats.counter("imu"), 20);
  }
}

// ---------- triggers ----------

// Clouds stamped 0 whose time comes from a std_msgs/Header trigger with the same seq; even
// scans are recorded after their trigger, odd ones before it.
void writeTriggeredBag(const std::string& path, bool second_header_topic = false) {
  BagWriter w(path);
  for (int i = 0; i < 200; ++i) w.writeImu("/imu", "base_link", imuAt(sec(1000.0 + 0.01 * i)), i);
  for (int i = 0; i < 10; ++i) {
    const double ti = 1000.05 + 0.1 * i;
    const std::uint32_t seq = 100 + i;
    w.setRecordTimeOffset(sec(0.02));
    w.writeHeader("/trigger", "PB4", sec(ti), seq);
    const double cloud_record = i % 2 == 0 ? ti + 0.06 : ti - 0.03;
    w.setRecordTimeOffset(sec(cloud_record));  // stamp is 0: record time = offset
    w.writeCloud("/radar", "", 0, makePoints(i + 1, i), {}, seq);
  }
  w.setRecordTimeOffset(sec(1001.5));
  w.writeCloud("/radar", "", 0, makePoints(3, 0), {}, 500);  // no trigger
  w.setRecordTimeOffset(0);
  w.writeHeader("/trigger", "PB4", sec(1001.6), 600);  // no cloud
  if (second_header_topic) w.writeHeader("/other_trigger", "PB5", sec(1001.7), 1);
  w.close();
}

TEST(BagRoundTrip, TriggerStampsPairBySeqOnEitherSide) {
  TempDir dir;
  const std::string path = dir.file("trigger.bag");
  writeTriggeredBag(path);
  BagInputConfig cfg;
  cfg.imu_topic = "/imu";
  cfg.radars.push_back({"/radar", "/trigger", "", ""});
  RunStats stats;
  const auto messages = readAll(path, cfg, &stats);
  EXPECT_TRUE(monotonic(messages));
  const auto scans = only<RadarScan>(messages);
  ASSERT_EQ(scans.size(), 10u);
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(scans[i].t, sec(1000.05 + 0.1 * i)) << i;
    EXPECT_EQ(scans[i].points.size(), static_cast<std::size_t>(i + 1)) << i;
  }
  EXPECT_EQ(only<ImuSample>(messages).size(), 200u);
  EXPECT_EQ(stats.counter("radar0/scans"), 10);
  EXPECT_EQ(stats.counter("radar0/unpaired_scans"), 1);
  EXPECT_EQ(stats.counter("radar0/unpaired_triggers"), 1);
  EXPECT_EQ(stats.counter("radar0/late_dropped"), 0);
  EXPECT_EQ(stats.counter("imu/late_dropped"), 0);
}

TEST(BagRoundTrip, ZeroConfigFindsTheTriggerOfStampZeroClouds) {
  TempDir dir;
  const std::string path = dir.file("trigger.bag");
  writeTriggeredBag(path);
  std::vector<std::string> notes;
  const BagInputConfig cfg = resolveInput(inspectBag(path), {}, &notes);
  ASSERT_EQ(cfg.radars.size(), 1u);
  EXPECT_EQ(cfg.radars[0].trigger_topic, "/trigger");
  EXPECT_THAT(notes, Contains(AllOf(HasSubstr("radar0 trigger: /trigger"), HasSubstr("same seq"))));
  EXPECT_EQ(only<RadarScan>(readAll(path, cfg)).size(), 10u);

  // Two Header topics: ambiguous, the error lists both.
  const std::string path2 = dir.file("trigger2.bag");
  writeTriggeredBag(path2, true);
  const std::string err = errorOf([&] { resolveInput(inspectBag(path2), {}, nullptr); });
  EXPECT_THAT(err, AllOf(HasSubstr(path2), HasSubstr("/radar"), HasSubstr("header.stamp 0"),
                         HasSubstr("/trigger"), HasSubstr("/other_trigger")));
}

// ---------- ordering ----------

TEST(BagRoundTrip, HeaderTimeOrderDespiteShuffledRecordTimes) {
  TempDir dir;
  const std::string path = dir.file("shuffled.bag");
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.2, 0.2);
  int n_imu = 0, n_scan = 0, n_gt = 0;
  {
    BagWriter w(path);
    const double offset = 1e5;  // record clock far from the header clock, as in the shared bag
    for (int i = 0; i < 1000; ++i) {
      const double t = 50.0 + 0.005 * i;
      w.setRecordTimeOffset(sec(offset + jitter(rng)));
      w.writeImu("/imu", "imu", imuAt(sec(t)), i);
      ++n_imu;
      if (i % 20 == 3) {
        w.setRecordTimeOffset(sec(offset + jitter(rng)));
        w.writeCloud("/radar", "radar", sec(t + 0.001), makePoints(4, i), {}, i);
        ++n_scan;
      }
      if (i % 10 == 7) {
        w.setRecordTimeOffset(sec(offset + jitter(rng)));
        Pose3 T;
        T.p = {0.01 * i, 0.0, 0.0};
        w.writePose("/gt", "map", sec(t + 0.002), T);
        ++n_gt;
      }
    }
    w.close();
  }
  BagInputConfig cfg;
  cfg.imu_topic = "/imu";
  cfg.radars.push_back({"/radar", "", "", ""});
  cfg.ground_truth_topic = "/gt";
  cfg.reorder_window_s = 0.5;
  RunStats stats;
  BagReader reader(path, cfg);
  std::vector<BagMessage> messages;
  BagMessage m;
  while (reader.next(&m)) messages.push_back(m);
  stats = reader.stats();
  EXPECT_TRUE(monotonic(messages));
  EXPECT_EQ(only<ImuSample>(messages).size(), static_cast<std::size_t>(n_imu));
  EXPECT_EQ(only<RadarScan>(messages).size(), static_cast<std::size_t>(n_scan));
  EXPECT_EQ(only<GroundTruthPose>(messages).size(), static_cast<std::size_t>(n_gt));
  EXPECT_EQ(stats.counter("ground_truth"), n_gt);
  EXPECT_NEAR(reader.durationSeconds(), 0.005 * 999, 0.01);
  // Streaming: about (window + disorder) * rate messages are buffered, not the whole bag.
  EXPECT_GT(stats.counter("reorder_buffer_peak"), 50);
  EXPECT_LT(stats.counter("reorder_buffer_peak"), 300);

  // Without a reorder window the disorder cannot be absorbed: late messages are dropped and
  // counted, and the output stays ordered.
  cfg.reorder_window_s = 0.0;
  const auto strict = readAll(path, cfg, &stats);
  EXPECT_TRUE(monotonic(strict));
  EXPECT_GT(stats.counter("imu/late_dropped"), 0);
  EXPECT_EQ(static_cast<std::int64_t>(strict.size()) + stats.counter("imu/late_dropped") +
                stats.counter("radar0/late_dropped") + stats.counter("ground_truth/late_dropped"),
            n_imu + n_scan + n_gt);
}

// ---------- tf_static ----------

bool near(const Pose3& a, const Pose3& b) {
  return (a.p - b.p).norm() < 1e-9 && a.q.angularDistance(b.q) < 1e-9;
}

TEST(BagInventory, TfStaticChainsInEitherDirection) {
  TempDir dir;
  const std::string path = dir.file("tf.bag");
  Pose3 T_bm, T_mr, T_bi;
  T_bm.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  T_bm.p = {0.5, 0.1, 0.2};
  T_mr.q = Eigen::Quaterniond(Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitY()));
  T_mr.p = {0.05, 0.0, 0.03};
  T_bi.p = {0.0, 0.0, 0.1};
  {
    BagWriter w(path);
    w.writeTfStatic(sec(10.0), {{"base_link", "mount"}}, {T_bm});
    w.writeTfStatic(sec(10.0), {{"mount", "radar"}, {"/base_link", "imu_link"}}, {T_mr, T_bi});
    w.writeImu("/imu", "imu_link", imuAt(sec(10.0)));
    w.close();
  }
  const BagInventory inv = inspectBag(path);
  ASSERT_EQ(inv.tf_static.size(), 3u);
  ASSERT_NE(inv.find("/tf_static"), nullptr);
  EXPECT_EQ(inv.find("/tf_static")->message_count, 2u);
  EXPECT_EQ(inv.find("/tf_static")->datatype, "tf2_msgs/TFMessage");

  const auto T_br = lookupStatic(inv, "base_link", "radar");
  ASSERT_TRUE(T_br);
  EXPECT_TRUE(near(*T_br, T_bm * T_mr));
  const auto T_rb = lookupStatic(inv, "radar", "base_link");
  ASSERT_TRUE(T_rb);
  EXPECT_TRUE(near(*T_rb, (T_bm * T_mr).inverse()));
  const auto T_ir = lookupStatic(inv, "imu_link", "/radar");
  ASSERT_TRUE(T_ir);
  EXPECT_TRUE(near(*T_ir, T_bi.inverse() * T_bm * T_mr));
  const auto T_bb = lookupStatic(inv, "base_link", "base_link");
  ASSERT_TRUE(T_bb);
  EXPECT_TRUE(near(*T_bb, Pose3{}));
  EXPECT_FALSE(lookupStatic(inv, "base_link", "camera"));
}

// ---------- discovery ----------

TEST(BagInventory, ZeroConfigDiscoveryFindsImuRadarsAndGroundTruth) {
  TempDir dir;
  const std::string path = dir.file("discovery.bag");
  {
    BagWriter w(path);
    CloudLayout named_doppler;
    named_doppler.doppler_field = "doppler";
    CloudLayout no_doppler;
    no_doppler.doppler_field = "range";  // a lidar-like cloud: no Doppler field
    for (int i = 0; i < 5; ++i) {
      const double t = 20.0 + 0.1 * i;
      w.writeImu("/imu", "imu_link", imuAt(sec(t)), i);
      w.writeCloud("/radar_a", "radar_a", sec(t + 0.01), makePoints(3, i), {}, i);
      w.writeCloud("/radar_b", "radar_b", sec(t + 0.02), makePoints(4, i), named_doppler, i);
      w.writeCloud("/lidar", "lidar", sec(t + 0.03), makePoints(6, i), no_doppler, i);
      Pose3 T;
      w.writePose("/gt", "map", sec(t + 0.04), T);
    }
    w.close();
  }
  const BagInventory inv = inspectBag(path);
  ASSERT_EQ(inv.topics.size(), 5u);
  ASSERT_NE(inv.find("/imu"), nullptr);
  EXPECT_EQ(inv.find("/imu")->datatype, "sensor_msgs/Imu");
  EXPECT_EQ(inv.find("/imu")->message_count, 5u);
  EXPECT_EQ(inv.find("/imu")->frame_id, "imu_link");
  EXPECT_EQ(inv.find("/radar_b")->frame_id, "radar_b");
  EXPECT_EQ(inv.find("/gt")->frame_id, "map");
  EXPECT_EQ(inv.find("/nope"), nullptr);

  std::vector<std::string> notes;
  BagInputConfig in;
  in.ground_truth_topic = "auto";
  const BagInputConfig cfg = resolveInput(inv, in, &notes);
  EXPECT_EQ(cfg.imu_topic, "/imu");
  ASSERT_EQ(cfg.radars.size(), 2u);
  EXPECT_EQ(cfg.radars[0].topic, "/radar_a");
  EXPECT_EQ(cfg.radars[0].doppler_field, "velocity");
  EXPECT_EQ(cfg.radars[0].trigger_topic, "");
  EXPECT_EQ(cfg.radars[1].topic, "/radar_b");
  EXPECT_EQ(cfg.radars[1].doppler_field, "doppler");
  EXPECT_EQ(cfg.ground_truth_topic, "/gt");
  EXPECT_THAT(notes, Contains("imu: /imu (sensor_msgs/Imu, 5 msgs, frame imu_link)"));
  EXPECT_THAT(notes, Contains(AllOf(HasSubstr("skipped cloud topic /lidar"), HasSubstr("no Doppler field"),
                                    HasSubstr("x, y, z, intensity, range"))));
  EXPECT_THAT(notes, Contains(AllOf(HasSubstr("radar1: /radar_b"), HasSubstr("'doppler'"))));
  EXPECT_THAT(notes, Contains(HasSubstr("ground truth: /gt (geometry_msgs/PoseStamped, 5 msgs")));

  RunStats stats;
  const auto messages = readAll(path, cfg, &stats);
  EXPECT_TRUE(monotonic(messages));
  const auto scans = only<RadarScan>(messages);
  ASSERT_EQ(scans.size(), 10u);
  for (const RadarScan& s : scans) EXPECT_EQ(s.points.size(), s.radar_id == 0 ? 3u : 4u);
  EXPECT_EQ(stats.counter("radar0/scans"), 5);
  EXPECT_EQ(stats.counter("radar1/scans"), 5);
  EXPECT_EQ(stats.counter("ground_truth"), 5);

  // ground_truth "auto" without any pose topic resolves to none, with a note.
  const std::string path2 = dir.file("no_gt.bag");
  {
    BagWriter w(path2);
    w.writeImu("/imu", "imu_link", imuAt(sec(1.0)));
    w.writeCloud("/radar", "r", sec(1.0), makePoints(2, 0));
  }
  notes.clear();
  const BagInputConfig cfg2 = resolveInput(inspectBag(path2), in, &notes);
  EXPECT_EQ(cfg2.ground_truth_topic, "");
  EXPECT_THAT(notes, Contains(HasSubstr("ground truth: none")));
}

TEST(BagInventory, AmbiguousOrMissingImuNamesTheCandidates) {
  TempDir dir;
  const std::string path = dir.file("two_imus.bag");
  {
    BagWriter w(path);
    w.writeImu("/imu_a", "a", imuAt(sec(1.0)));
    w.writeImu("/imu_b", "b", imuAt(sec(1.0)));
    w.writeCloud("/radar", "r", sec(1.0), makePoints(2, 0));
  }
  const BagInventory inv = inspectBag(path);
  EXPECT_THAT(errorOf([&] { resolveInput(inv, {}, nullptr); }),
              AllOf(HasSubstr(path), HasSubstr("/imu_a"), HasSubstr("/imu_b"), HasSubstr("imu_topic")));
  BagInputConfig cfg;
  cfg.imu_topic = "/imu_c";
  EXPECT_THAT(errorOf([&] { resolveInput(inv, cfg, nullptr); }), AllOf(HasSubstr(path), HasSubstr("/imu_c")));
  cfg.imu_topic = "/radar";
  EXPECT_THAT(errorOf([&] { resolveInput(inv, cfg, nullptr); }),
              AllOf(HasSubstr("/radar"), HasSubstr("sensor_msgs/PointCloud2"),
                    HasSubstr("expected sensor_msgs/Imu")));

  const std::string path2 = dir.file("no_imu.bag");
  {
    BagWriter w(path2);
    w.writeCloud("/radar", "r", sec(1.0), makePoints(2, 0));
  }
  EXPECT_THAT(errorOf([&] { resolveInput(inspectBag(path2), {}, nullptr); }),
              AllOf(HasSubstr(path2), HasSubstr("0 sensor_msgs/Imu topics")));
}

TEST(BagInventory, ConfiguredCloudWithoutDopplerFieldIsAnError) {
  TempDir dir;
  const std::string path = dir.file("lidar.bag");
  {
    BagWriter w(path);
    CloudLayout no_doppler;
    no_doppler.doppler_field = "range";
    CloudLayout named;
    named.doppler_field = "doppler";
    w.writeImu("/imu", "imu", imuAt(sec(1.0)));
    w.writeCloud("/lidar", "lidar", sec(1.0), makePoints(2, 0), no_doppler);
    w.writeCloud("/radar_b", "radar_b", sec(1.0), makePoints(2, 0), named);
  }
  const BagInventory inv = inspectBag(path);
  BagInputConfig cfg;
  cfg.radars.push_back({"/lidar", "", "", ""});
  EXPECT_THAT(errorOf([&] { resolveInput(inv, cfg, nullptr); }),
              AllOf(HasSubstr(path), HasSubstr("topic /lidar"), HasSubstr("velocity, doppler, v_doppler_mps"),
                    HasSubstr("fields present: x, y, z, intensity, range")));
  cfg.radars = {{"/radar_b", "", "velocity", ""}};
  EXPECT_THAT(
      errorOf([&] { resolveInput(inv, cfg, nullptr); }),
      AllOf(HasSubstr("topic /radar_b"), HasSubstr("'velocity'"), HasSubstr("x, y, z, intensity, doppler")));
  // Zero-config with only a Doppler-less cloud: nothing to use.
  const std::string path2 = dir.file("lidar_only.bag");
  {
    BagWriter w(path2);
    CloudLayout no_doppler;
    no_doppler.doppler_field = "range";
    w.writeImu("/imu", "imu", imuAt(sec(1.0)));
    w.writeCloud("/lidar", "lidar", sec(1.0), makePoints(2, 0), no_doppler);
  }
  EXPECT_THAT(errorOf([&] { resolveInput(inspectBag(path2), {}, nullptr); }),
              AllOf(HasSubstr(path2), HasSubstr("no sensor_msgs/PointCloud2 topic with a Doppler field")));
}

// ---------- malformed input ----------

sensor_msgs::PointCloud2 tiCloud(double stamp, std::uint32_t width) {
  sensor_msgs::PointCloud2 msg;
  msg.header.stamp = ros::Time(stamp);
  msg.header.frame_id = "radar";
  const char* names[] = {"x", "y", "z", "intensity", "velocity"};
  const std::uint32_t offsets[] = {0, 4, 8, 16, 20};
  for (int i = 0; i < 5; ++i) {
    sensor_msgs::PointField f;
    f.name = names[i];
    f.offset = offsets[i];
    f.datatype = sensor_msgs::PointField::FLOAT32;
    f.count = 1;
    msg.fields.push_back(f);
  }
  msg.height = 1;
  msg.width = width;
  msg.point_step = 32;
  msg.row_step = 32 * width;
  msg.data.assign(msg.row_step, 0);
  return msg;
}

TEST(BagReader, MalformedCloudsNameTopicFieldAndTime) {
  TempDir dir;
  const std::string short_path = dir.file("short.bag");
  const std::string field_path = dir.file("field.bag");
  {
    rosbag::Bag bag(short_path, rosbag::bagmode::Write);
    bag.write("/bad", ros::Time(12.0), tiCloud(12.0, 4));
    sensor_msgs::PointCloud2 msg = tiCloud(12.5, 4);
    msg.data.resize(100);  // shorter than width * point_step
    bag.write("/bad", ros::Time(12.5), msg);
  }
  {
    rosbag::Bag bag(field_path, rosbag::bagmode::Write);
    sensor_msgs::PointCloud2 msg = tiCloud(7.25, 2);
    msg.fields[4].offset = 30;
    bag.write("/bad", ros::Time(7.25), msg);
  }
  BagInputConfig cfg;
  cfg.radars.push_back({"/bad", "", "", ""});
  {
    // The error surfaces when the bad message is read, which may be before earlier, buffered
    // messages come out.
    BagReader reader(short_path, cfg);
    BagMessage m;
    EXPECT_THAT(errorOf([&] {
                  while (reader.next(&m)) {
                  }
                }),
                AllOf(HasSubstr(short_path), HasSubstr("topic /bad"), HasSubstr("data size 100"),
                      HasSubstr("t=12.500000000")));
  }
  BagReader reader(field_path, cfg);
  BagMessage m;
  EXPECT_EQ(
      errorOf([&] { reader.next(&m); }),
      "bag " + field_path +
          ": topic /bad: field 'velocity' at offset 30 (FLOAT32) exceeds point_step 32 at t=7.250000000");
}

TEST(BagInventory, MissingOrInvalidFilesNameTheFile) {
  TempDir dir;
  const std::string missing = dir.file("missing.bag");
  EXPECT_THAT(errorOf([&] { inspectBag(missing); }), AllOf(HasSubstr(missing), HasSubstr("no such file")));
  const std::string text = dir.file("text.bag");
  std::ofstream(text) << "this is not a bag\n";
  EXPECT_THAT(errorOf([&] { inspectBag(text); }), HasSubstr(text));
  EXPECT_THAT(errorOf([&] { BagReader reader(text, {}); }), HasSubstr(text));
  const std::string truncated = dir.file("truncated.bag");
  {
    BagWriter w(dir.file("full.bag"));
    for (int i = 0; i < 100; ++i) w.writeImu("/imu", "imu", imuAt(sec(1.0 + 0.01 * i)));
  }
  fs::copy_file(dir.file("full.bag"), truncated);
  fs::resize_file(truncated, fs::file_size(truncated) / 2);
  EXPECT_THAT(errorOf([&] {
                const BagInventory inv = inspectBag(truncated);
                readAll(truncated, resolveInput(inv, {}, nullptr));
              }),
              AllOf(HasSubstr(truncated), HasSubstr("cut short"), HasSubstr("rosbag reindex " + truncated)));
  // A recording that never closed (killed, power lost) has index_pos 0 in its bag header record.
  const std::string unindexed = dir.file("unindexed.bag");
  {
    std::ifstream in(dir.file("full.bag"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t at = bytes.find("index_pos=");
    ASSERT_NE(at, std::string::npos);
    bytes.replace(at + 10, 8, std::string(8, '\0'));
    std::ofstream(unindexed, std::ios::binary) << bytes;
  }
  EXPECT_THAT(errorOf([&] { inspectBag(unindexed); }),
              AllOf(HasSubstr(unindexed), HasSubstr("did not end cleanly"), HasSubstr("rosbag reindex")));
  const std::string ros2 = dir.file("ros2.db3");
  std::ofstream(ros2) << "SQLite format 3" << '\0' << "rest";
  EXPECT_THAT(errorOf([&] { inspectBag(ros2); }), AllOf(HasSubstr(ros2), HasSubstr("ROS 2")));
  EXPECT_THAT(errorOf([&] { BagWriter w(dir.file("no_such_dir/out.bag")); }),
              HasSubstr("no_such_dir/out.bag"));
}

TEST(BagReader, MissingConfiguredTopicIsAnError) {
  TempDir dir;
  const std::string path = dir.file("imu.bag");
  {
    BagWriter w(path);
    w.writeImu("/imu", "imu", imuAt(sec(1.0)));
  }
  BagInputConfig cfg;
  cfg.imu_topic = "/imu";
  cfg.radars.push_back({"/radar", "", "", ""});
  EXPECT_THAT(errorOf([&] { BagReader reader(path, cfg); }), AllOf(HasSubstr(path), HasSubstr("/radar")));
  cfg.radars.clear();
  cfg.ground_truth_topic = "auto";
  EXPECT_THAT(errorOf([&] { BagReader reader(path, cfg); }), HasSubstr("resolveInput"));
}

// ---------- message contents ----------

TEST(BagReader, ImuOrientationGroundTruthAndNanPoints) {
  TempDir dir;
  const std::string path = dir.file("contents.bag");
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  Pose3 T_gt;
  T_gt.q = Eigen::Quaterniond(Eigen::AngleAxisd(-1.1, Eigen::Vector3d::UnitZ()));
  T_gt.p = {3.0, -4.0, 0.5};
  {
    BagWriter w(path);
    ImuSample with = imuAt(sec(5.0));
    with.has_orientation = true;
    with.q_wi = q;
    w.writeImu("/imu", "imu", with, 1);
    w.writeImu("/imu", "imu", imuAt(sec(5.01)), 2);
    w.writeOdometry("/odom", "odom", "base_link", sec(5.02), T_gt);
    auto pts = makePoints(4, 0);
    pts[1].p_r.x() = std::numeric_limits<double>::quiet_NaN();
    pts[2].doppler = std::numeric_limits<double>::infinity();
    w.writeCloud("/radar", "radar", sec(5.03), pts);
  }
  BagInputConfig in;
  in.ground_truth_topic = "auto";
  const BagInputConfig cfg = resolveInput(inspectBag(path), in, nullptr);
  EXPECT_EQ(cfg.ground_truth_topic, "/odom");
  RunStats stats;
  const auto messages = readAll(path, cfg, &stats);
  const auto imu = only<ImuSample>(messages);
  ASSERT_EQ(imu.size(), 2u);
  EXPECT_TRUE(imu[0].has_orientation);
  EXPECT_LT(imu[0].q_wi.angularDistance(q), 1e-12);
  EXPECT_FALSE(imu[1].has_orientation);
  EXPECT_EQ(imu[1].accel_i, Eigen::Vector3d(0.1, -0.2, 9.8));
  EXPECT_EQ(imu[1].gyro_i, Eigen::Vector3d(0.01, 0.02, -0.03));
  const auto gt = only<GroundTruthPose>(messages);
  ASSERT_EQ(gt.size(), 1u);
  EXPECT_EQ(gt[0].pose.t, sec(5.02));
  EXPECT_TRUE(near(gt[0].pose.T_wb, T_gt));
  const auto scans = only<RadarScan>(messages);
  ASSERT_EQ(scans.size(), 1u);
  EXPECT_EQ(scans[0].points.size(), 2u);
  EXPECT_EQ(stats.counter("radar0/nan_points"), 2);
  EXPECT_EQ(stats.counter("radar0/points"), 2);
  EXPECT_EQ(stats.counter("imu"), 2);
  EXPECT_EQ(stats.counter("ground_truth"), 1);
}

// ---------- barometer ----------

PressureSample pressureAt(Timestamp t, double pa, double variance = 4.0) {
  PressureSample p;
  p.t = t;
  p.pressure_pa = pa;
  p.variance_pa2 = variance;
  return p;
}

TEST(BagReader, PressureComesInTimeOrderWithImuAndRadar) {
  TempDir dir;
  const std::string path = dir.file("baro.bag");
  {
    BagWriter w(path);
    // Record order is not header order: the barometer's messages are recorded late.
    for (int i = 0; i < 20; ++i) w.writeImu("/imu", "imu", imuAt(sec(2.0 + 0.005 * i)));
    w.writeCloud("/radar", "radar", sec(2.042), makePoints(3, 0));
    w.setRecordTimeOffset(sec(0.2));
    for (int i = 0; i < 5; ++i)
      w.writePressure("/baro", "baro", pressureAt(sec(2.001 + 0.02 * i), 100184.0 + i));
  }
  BagInputConfig in;
  in.pressure_topic = "/baro";
  const BagInputConfig cfg = resolveInput(inspectBag(path), in, nullptr);
  EXPECT_EQ(cfg.pressure_topic, "/baro");
  RunStats stats;
  const auto messages = readAll(path, cfg, &stats);
  EXPECT_TRUE(monotonic(messages));
  const auto baro = only<PressureSample>(messages);
  ASSERT_EQ(baro.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(baro[static_cast<std::size_t>(i)].t, sec(2.001 + 0.02 * i));
    EXPECT_EQ(baro[static_cast<std::size_t>(i)].pressure_pa, 100184.0 + i);
    EXPECT_EQ(baro[static_cast<std::size_t>(i)].variance_pa2, 4.0);
  }
  EXPECT_EQ(only<ImuSample>(messages).size(), 20u);
  EXPECT_EQ(only<RadarScan>(messages).size(), 1u);
  EXPECT_EQ(stats.counter("pressure"), 5);
  EXPECT_EQ(stats.counter("pressure/late_dropped"), 0);
  // Not configured: not read.
  in.pressure_topic.clear();
  EXPECT_TRUE(only<PressureSample>(readAll(path, resolveInput(inspectBag(path), in, nullptr))).empty());
  // A configured topic must exist and be a FluidPressure.
  in.pressure_topic = "/barometer";
  EXPECT_THAT(errorOf([&] { resolveInput(inspectBag(path), in, nullptr); }),
              AllOf(HasSubstr(path), HasSubstr("pressure topic /barometer"), HasSubstr("not found")));
  in.pressure_topic = "/imu";
  EXPECT_THAT(
      errorOf([&] { resolveInput(inspectBag(path), in, nullptr); }),
      AllOf(HasSubstr("pressure topic /imu is sensor_msgs/Imu"), HasSubstr("sensor_msgs/FluidPressure")));
}

TEST(BagReader, InvalidPressureNamesTopicAndTime) {
  TempDir dir;
  struct Case {
    const char* name;
    double pressure, variance;
    const char* what;
  };
  const Case cases[] = {
      {"nan", std::numeric_limits<double>::quiet_NaN(), 0.0, "invalid fluid_pressure nan Pa"},
      {"negative", -5.0, 0.0, "invalid fluid_pressure -5 Pa"},
      {"zero", 0.0, 0.0, "invalid fluid_pressure 0 Pa"},
      {"infinite variance", 100184.0, std::numeric_limits<double>::infinity(), "invalid variance inf Pa^2"},
      {"negative variance", 100184.0, -1.0, "invalid variance -1 Pa^2"}};
  for (const Case& c : cases) {
    const std::string path = dir.file(std::string(c.name) + ".bag");
    {
      rosbag::Bag bag(path, rosbag::bagmode::Write);
      sensor_msgs::FluidPressure good;
      good.header.stamp = ros::Time(3.0);
      good.fluid_pressure = 100184.0;
      bag.write("/baro", ros::Time(3.0), good);
      sensor_msgs::FluidPressure bad = good;
      bad.header.stamp = ros::Time(3.25);
      bad.fluid_pressure = c.pressure;
      bad.variance = c.variance;
      bag.write("/baro", ros::Time(3.25), bad);
    }
    BagInputConfig cfg;
    cfg.pressure_topic = "/baro";
    EXPECT_THAT(errorOf([&] { readAll(path, cfg); }), AllOf(HasSubstr("bag " + path + ": topic /baro: "),
                                                            HasSubstr(c.what), HasSubstr("t=3.250000000")))
        << c.name;
  }
}

// ---------- record delays, duplicates ----------

// 4 s of IMU at 200 Hz recorded on time, and 80 radar scans at 20 Hz whose record time is the
// header stamp + delay(k) for scan k.
void writeDelayedRadarBag(const std::string& path, const std::function<double(int)>& delay) {
  BagWriter w(path);
  for (int i = 0; i < 800; ++i) w.writeImu("/imu", "imu", imuAt(sec(10.0 + 0.005 * i)), i);
  for (int k = 0; k < 80; ++k) {
    w.setRecordTimeOffset(sec(delay(k)));
    w.writeCloud("/radar", "radar", sec(10.0025 + 0.05 * k), makePoints(3, k), {}, k);
  }
}

BagInputConfig imuAndRadar(double window_s = 0.5) {
  BagInputConfig cfg;
  cfg.imu_topic = "/imu";
  cfg.radars.push_back({"/radar", "", "", ""});
  cfg.reorder_window_s = window_s;
  return cfg;
}

TEST(BagReader, ATopicRecordedLateIsWaitedForNotDropped) {
  // A radar driver that publishes 0.7 s after the stamp (beyond the 0.5 s window), and a writer
  // that put the radar 30 s after its stamps: a constant delay is measured, not windowed.
  for (const double delay_s : {0.7, 30.0}) {
    SCOPED_TRACE(delay_s);
    TempDir dir;
    const std::string path = dir.file("late_radar.bag");
    writeDelayedRadarBag(path, [&](int) { return delay_s; });
    RunStats stats;
    BagReader reader(path, imuAndRadar());
    std::vector<BagMessage> messages;
    BagMessage m;
    while (reader.next(&m)) messages.push_back(m);
    stats = reader.stats();
    EXPECT_TRUE(monotonic(messages));
    // Every message comes out: nothing is late once the delay is known.
    EXPECT_EQ(only<RadarScan>(messages).size(), 80u);
    EXPECT_EQ(only<ImuSample>(messages).size(), 800u);
    EXPECT_EQ(stats.counter("radar0/late_dropped"), 0);
    EXPECT_EQ(stats.counter("imu/late_dropped"), 0);
    EXPECT_TRUE(reader.notes().empty());
    // Streaming: the IMU is held back for about (delay + window) * 200 Hz (+ a few scans), and
    // never more than the whole bag (880 messages) when the delay is longer than the bag.
    const double held = std::min(delay_s + 0.5, 4.0) * 200.0;
    EXPECT_GT(stats.counter("reorder_buffer_peak"), held - 20);
    EXPECT_LT(stats.counter("reorder_buffer_peak"), held + 60);
  }
}

TEST(BagReader, ADelayThatJumpsDropsScansAndSaysWhichTopicAndOption) {
  TempDir dir;
  // The delay jumps from 0 to 1 s at scan 40: the IMU has been passed on up to about
  // record time - 0.5 s window by then, so the scans stamped in the next 1 - 0.5 = 0.5 s (10 at
  // 20 Hz) are late: 12.5% of the topic, above the 2% that warrants a note.
  const std::string path = dir.file("jump1.bag");
  writeDelayedRadarBag(path, [](int k) { return k < 40 ? 0.0 : 1.0; });
  {
    BagReader reader(path, imuAndRadar());
    BagMessage m;
    std::vector<BagMessage> messages;
    while (reader.next(&m)) messages.push_back(m);
    EXPECT_TRUE(monotonic(messages));
    const std::int64_t late = reader.stats().counter("radar0/late_dropped");
    EXPECT_GE(late, 9);
    EXPECT_LE(late, 11);
    EXPECT_EQ(static_cast<std::int64_t>(only<RadarScan>(messages).size()) + late, 80);
    ASSERT_EQ(reader.notes().size(), 1u);
    EXPECT_THAT(
        reader.notes()[0],
        AllOf(HasSubstr(path), HasSubstr("topic /radar"), HasSubstr(fmt::format("{} of 80 messages", late)),
              HasSubstr("radar0/late_dropped"), HasSubstr("input.reorder_window_s")));
  }
  // A 1.5 s window absorbs the 1 s jump: nothing dropped, no note.
  {
    RunStats stats;
    EXPECT_EQ(only<RadarScan>(readAll(path, imuAndRadar(1.5), &stats)).size(), 80u);
    EXPECT_EQ(stats.counter("radar0/late_dropped"), 0);
  }

  // A 3 s jump at scan 20 makes the next 3 - 0.5 = 2.5 s (50 scans) late: once more than half the
  // topic (and at least 20 scans) is lost the run is meaningless, and the reader stops.
  const std::string path3 = dir.file("jump3.bag");
  writeDelayedRadarBag(path3, [](int k) { return k < 20 ? 0.0 : 3.0; });
  EXPECT_THAT(errorOf([&] { readAll(path3, imuAndRadar()); }),
              AllOf(HasSubstr(path3), HasSubstr("topic /radar"), HasSubstr("dropped as late"),
                    HasSubstr("input.reorder_window_s")));
  EXPECT_EQ(only<RadarScan>(readAll(path3, imuAndRadar(3.5))).size(), 80u);
}

TEST(BagReader, ARadarOnAnotherClockIsNotWaitedForWithoutEnd) {
  // IMU and radar at 1 Hz over 4000 s, the radar stamped an hour behind (its own clock): waiting
  // for it would hold 3600 s of everything else. Past kMaxRecordDelaySpreadSeconds (300 s) its
  // scans are late instead, and the reader stops once more than half of them (>= 20) are.
  TempDir dir;
  const std::string path = dir.file("other_clock.bag");
  {
    BagWriter w(path);
    for (int i = 0; i < 4000; ++i) {
      w.setRecordTimeOffset(0);
      w.writeImu("/imu", "imu", imuAt(sec(10.0 + i)), i);
      w.setRecordTimeOffset(sec(3600.0));
      w.writeCloud("/radar", "radar", sec(10.5 + i), makePoints(1, i), {}, i);
    }
  }
  EXPECT_THAT(errorOf([&] { readAll(path, imuAndRadar()); }),
              AllOf(HasSubstr(path), HasSubstr("topic /radar"), HasSubstr("3600.000 s on /radar"),
                    HasSubstr("input.reorder_window_s")));
  // A window beyond the spread is the explicit choice to wait (and hold 3600 IMU samples).
  RunStats stats;
  EXPECT_EQ(only<RadarScan>(readAll(path, imuAndRadar(4000.0), &stats)).size(), 4000u);
  EXPECT_GT(stats.counter("reorder_buffer_peak"), 3600);
}

TEST(BagReader, ExactDuplicatesAreDroppedAndCounted) {
  TempDir dir;
  const std::string path = dir.file("dup.bag");
  {
    BagWriter w(path);
    for (int i = 0; i < 100; ++i) {
      const ImuSample s = imuAt(sec(3.0 + 0.005 * i));
      w.writeImu("/imu", "imu", s, i);
      w.writeImu("/imu", "imu", s, i);  // written twice, as a bag merge gone wrong does
      if (i % 10 == 0) {
        for (int copy = 0; copy < 2; ++copy)
          w.writeCloud("/radar", "radar", sec(3.001 + 0.005 * i), makePoints(3, i), {}, i);
      }
    }
    // Same stamp, next seq: not an exact duplicate, kept.
    w.writeImu("/imu", "imu", imuAt(sec(3.0 + 0.005 * 99)), 100);
    // Same stamp and seq but other content (a driver that never sets seq and stamps a batch
    // once): not a duplicate either, kept.
    ImuSample other = imuAt(sec(3.0 + 0.005 * 99));
    other.accel_i.x() += 0.01;
    w.writeImu("/imu", "imu", other, 100);
  }
  RunStats stats;
  const auto messages = readAll(path, imuAndRadar(), &stats);
  EXPECT_TRUE(monotonic(messages));
  EXPECT_EQ(only<ImuSample>(messages).size(), 102u);
  EXPECT_EQ(only<RadarScan>(messages).size(), 10u);
  EXPECT_EQ(stats.counter("imu/duplicates_dropped"), 100);
  EXPECT_EQ(stats.counter("radar0/duplicates_dropped"), 10);
  EXPECT_EQ(stats.counter("imu/late_dropped"), 0);

  // Triggered clouds are stamped 0: seq tells a duplicate from the next scan. Scan 2 is written
  // twice and its trigger twice: one scan each.
  const std::string trig = dir.file("dup_trigger.bag");
  {
    BagWriter w(trig);
    for (int i = 0; i < 60; ++i) w.writeImu("/imu", "imu", imuAt(sec(5.0 + 0.01 * i)), i);
    for (int k = 0; k < 5; ++k) {
      const int copies = k == 2 ? 2 : 1;
      for (int c = 0; c < copies; ++c) {
        w.setRecordTimeOffset(0);
        w.writeHeader("/trigger", "t", sec(5.05 + 0.1 * k), 10 + k);
        w.setRecordTimeOffset(sec(5.07 + 0.1 * k));
        w.writeCloud("/radar", "", 0, makePoints(k + 1, k), {}, 10 + k);
      }
    }
  }
  BagInputConfig cfg = imuAndRadar();
  cfg.radars[0].trigger_topic = "/trigger";
  const auto scans = only<RadarScan>(readAll(trig, cfg, &stats));
  ASSERT_EQ(scans.size(), 5u);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(scans[k].t, sec(5.05 + 0.1 * k)) << k;
  EXPECT_EQ(stats.counter("radar0/duplicates_dropped"), 1);
  EXPECT_EQ(stats.counter("radar0/trigger/duplicates_dropped"), 1);
  EXPECT_EQ(stats.counter("radar0/unpaired_triggers"), 0);
  EXPECT_EQ(stats.counter("radar0/unpaired_scans"), 0);
}

// ---------- empty clouds, /tf ----------

sensor_msgs::PointCloud2 emptyCloudWithoutFields(double stamp) {
  sensor_msgs::PointCloud2 msg;
  msg.header.stamp = ros::Time(stamp);
  msg.header.frame_id = "radar";
  msg.height = 1;
  return msg;
}

TEST(BagInventory, DiscoveryLooksPastEmptyCloudsWithoutFields) {
  TempDir dir;
  const std::string path = dir.file("empty_first.bag");
  {
    rosbag::Bag bag(path, rosbag::bagmode::Write);
    sensor_msgs::Imu imu;
    imu.header.stamp = ros::Time(4.0);
    bag.write("/imu", ros::Time(4.0), imu);
    // The radar's first three scans saw nothing: the driver published them with no fields.
    for (int i = 0; i < 3; ++i)
      bag.write("/radar", ros::Time(4.0 + 0.1 * i), emptyCloudWithoutFields(4.0 + 0.1 * i));
    bag.write("/radar", ros::Time(4.3), tiCloud(4.3, 2));
    // A topic that never saw anything says nothing about a Doppler field.
    for (int i = 0; i < 2; ++i)
      bag.write("/idle", ros::Time(4.0 + 0.1 * i), emptyCloudWithoutFields(4.0 + 0.1 * i));
  }
  std::vector<std::string> notes;
  const BagInputConfig cfg = resolveInput(inspectBag(path), {}, &notes);
  ASSERT_EQ(cfg.radars.size(), 1u);
  EXPECT_EQ(cfg.radars[0].topic, "/radar");
  EXPECT_EQ(cfg.radars[0].doppler_field, "velocity");
  EXPECT_THAT(notes, Contains(AllOf(HasSubstr("skipped cloud topic /idle"),
                                    HasSubstr("all its 2 clouds are empty"))));
  // The empty scans are read as empty scans.
  const auto scans = only<RadarScan>(readAll(path, cfg));
  ASSERT_EQ(scans.size(), 4u);
  EXPECT_TRUE(scans[0].points.empty());
  EXPECT_FALSE(scans[0].has_intensity);  // no fields at all
  EXPECT_EQ(scans[3].points.size(), 2u);
  EXPECT_TRUE(scans[3].has_intensity);
}

TEST(BagInventory, TransformsOnlyOnTfAreAFallbackAssumedStatic) {
  TempDir dir;
  const std::string path = dir.file("tf.bag");
  Pose3 T_bi, T_br, T_br_later, T_ob, T_bc;
  T_bi.p = {0.0, 0.0, 0.1};
  T_br.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()));
  T_br.p = {0.8, 0.2, 0.3};
  T_br_later.p = {9.0, 9.0, 9.0};
  T_ob.p = {5.0, 0.0, 0.0};
  T_bc.p = {0.1, 0.0, 0.0};
  {
    BagWriter w(path);
    w.writeTfStatic(sec(50.0), {{"base_link", "imu_link"}}, {T_bi});
    // tf1-style recording: the radar mount is broadcast on /tf at 10 Hz, next to odometry (which
    // moves: no extrinsic) and a mount that jumps after its first sample (not static either).
    for (int k = 0; k < 30; ++k) {
      Pose3 T_imu_moved = T_bi;
      T_imu_moved.p.x() += 1.0;  // on /tf_static already: /tf does not override it
      Pose3 T_ob_now = T_ob;
      T_ob_now.p.x() += 0.05 * k;
      w.writeTf(
          sec(50.0 + 0.1 * k),
          {{"base_link", "radar"}, {"odom", "base_link"}, {"base_link", "imu_link"}, {"base_link", "mast"}},
          {T_br, T_ob_now, T_imu_moved, k == 0 ? T_bc : T_br_later});
    }
    // First seen after kTfFallbackSeconds of /tf: not read (inspecting stays cheap).
    w.writeTf(sec(50.0 + kTfFallbackSeconds + 1.0), {{"base_link", "camera"}}, {T_bc});
    w.writeImu("/imu", "imu_link", imuAt(sec(50.0)));
    w.writeCloud("/radar", "radar", sec(50.0), makePoints(2, 0));
  }
  const BagInventory inv = inspectBag(path);
  ASSERT_EQ(inv.tf_static.size(), 1u);
  ASSERT_EQ(inv.tf_fallback.size(), 1u);  // base_link -> radar; odom and the mast move
  bool from_tf = true;
  const auto T_bi_got = lookupStatic(inv, "base_link", "imu_link", &from_tf);
  ASSERT_TRUE(T_bi_got);
  EXPECT_TRUE(near(*T_bi_got, T_bi));
  EXPECT_FALSE(from_tf);
  const auto T_br_got = lookupStatic(inv, "base_link", "radar", &from_tf);
  ASSERT_TRUE(T_br_got);
  EXPECT_TRUE(near(*T_br_got, T_br));
  EXPECT_TRUE(from_tf);
  EXPECT_FALSE(lookupStatic(inv, "base_link", "camera"));
  EXPECT_FALSE(lookupStatic(inv, "base_link", "odom"));
  EXPECT_FALSE(lookupStatic(inv, "base_link", "mast"));

  std::vector<std::string> notes;
  resolveInput(inv, {}, &notes);
  EXPECT_THAT(notes, Contains(AllOf(HasSubstr("taken from /tf"), HasSubstr("assumed static"),
                                    HasSubstr("base_link -> radar"), Not(HasSubstr("odom -> base_link")))));

  // Why a frame is not linked, for the caller's error message.
  EXPECT_THAT(unlinkedFrameHint(inv, "base_footprint", "radar"),
              AllOf(HasSubstr("body frame 'base_footprint' appears nowhere"),
                    HasSubstr("base_link, imu_link"), HasSubstr("body_frame:")));
  EXPECT_THAT(unlinkedFrameHint(inv, "base_link", "camera"), HasSubstr("frame 'camera' appears nowhere"));
}

// rosbag_storage trusts every length and offset in a bag file and reads past its buffers on a
// damaged one (a bus error). Bytes overwritten anywhere, in plain or compressed chunks, must give an
// error or, where only a payload is hit, messages; never a crash (the sanitizer build checks every
// read).
class DamagedBag : public ::testing::TestWithParam<BagCompression> {};

TEST_P(DamagedBag, BytesOverwrittenAnywhereGiveAnErrorNotACrash) {
  TempDir dir;
  const std::string clean = dir.file("clean.bag");
  {
    BagWriter w(clean, GetParam());
    for (int i = 0; i < 400; ++i) {
      const double t = 1.0 + 0.005 * i;
      w.writeImu("/imu", "imu", imuAt(sec(t)), i);
      if (i % 20 == 0) w.writeCloud("/radar", "radar", sec(t + 0.001), makePoints(6, i), {}, i / 20);
    }
  }
  std::ifstream in(clean, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::mt19937 rng(7);
  int refused = 0, read = 0;
  for (int k = 0; k < 400; ++k) {
    std::string damaged = bytes;
    for (int e = 0; e <= k % 4; ++e) {
      const std::size_t at = std::uniform_int_distribution<std::size_t>(0, damaged.size() - 4)(rng);
      for (std::size_t b = 0; b < 4; ++b) damaged[at + b] = static_cast<char>(rng() & 0xff);
    }
    const std::string path = dir.file("damaged.bag");
    std::ofstream(path, std::ios::binary | std::ios::trunc) << damaged;
    try {
      (void)readAll(path, imuAndRadar());
      ++read;
    } catch (const std::runtime_error& e) {
      ++refused;
      EXPECT_THAT(e.what(), HasSubstr(path));
    }
  }
  std::cout << "damaged bags: " << refused << " refused, " << read << " read\n";
  EXPECT_GT(refused, 0);
  // Uncompressed, most bytes are payload, and those bags still read; compressed, nearly any damage
  // breaks the chunk.
  if (GetParam() == BagCompression::kNone) {
    EXPECT_GT(read, 0);
  }
  // The undamaged bag reads whole: the check refuses nothing that rosbag writes.
  EXPECT_EQ(only<ImuSample>(readAll(clean, imuAndRadar())).size(), 400u);
}

INSTANTIATE_TEST_SUITE_P(Compression, DamagedBag,
                         ::testing::Values(BagCompression::kNone, BagCompression::kLz4, BagCompression::kBz2),
                         [](const ::testing::TestParamInfo<BagCompression>& info) {
                           return std::string(info.param == BagCompression::kNone  ? "None"
                                              : info.param == BagCompression::kLz4 ? "Lz4"
                                                                                   : "Bz2");
                         });

}  // namespace
}  // namespace mrio
