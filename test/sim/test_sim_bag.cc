// The simulator's files parse back through MRIO's own reader with zero configuration.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/temp_dir.h"
#include "mrio/core/trajectory.h"
#include "mrio/drivers/bag_reader.h"
#include "mrio/pipeline/run_config.h"
#include "sim/sim_fixtures.h"

namespace mrio::sim {
namespace {

namespace fs = std::filesystem;

using TempDir = test::TempDir;

const TempDir& tempDir() {
  static const TempDir dir;
  return dir;
}

// The short noisy loop written once.
const SimOutputPaths& written() {
  static const SimOutputPaths paths = writeOutputs(testing::shortLoop(), tempDir().file("loop.bag"));
  return paths;
}

bool samePose(const Pose3& a, const Pose3& b, double tol) {
  return (a.p - b.p).norm() < tol && a.q.angularDistance(b.q) < tol;
}

TEST(SimBag, ZeroConfigDiscoveryFindsEverything) {
  const SimResult& r = testing::shortLoop();
  const BagInventory inv = inspectBag(written().bag);
  const BagTopicInfo* imu = inv.find("/imu");
  ASSERT_NE(imu, nullptr);
  EXPECT_EQ(imu->datatype, "sensor_msgs/Imu");
  EXPECT_EQ(imu->frame_id, "imu_link");
  EXPECT_EQ(imu->message_count, r.imu.size());
  const BagTopicInfo* gt = inv.find("/ground_truth/pose");
  ASSERT_NE(gt, nullptr);
  EXPECT_EQ(gt->datatype, "geometry_msgs/PoseStamped");
  EXPECT_EQ(gt->frame_id, "odom");
  EXPECT_GE(gt->message_count / r.duration, 50.0);

  std::vector<std::string> notes;
  BagInputConfig in;
  in.ground_truth_topic = "auto";
  const BagInputConfig resolved = resolveInput(inv, in, &notes);
  EXPECT_EQ(resolved.imu_topic, "/imu");
  EXPECT_EQ(resolved.ground_truth_topic, "/ground_truth/pose");
  ASSERT_EQ(resolved.radars.size(), r.options.rig.radars.size());
  for (const SimRadar& radar : r.options.rig.radars) {
    const BagTopicInfo* t = inv.find(radar.topic);
    ASSERT_NE(t, nullptr) << radar.topic;
    EXPECT_EQ(t->datatype, "sensor_msgs/PointCloud2");
    EXPECT_EQ(t->frame_id, radar.frame_id);
    const auto T = lookupStatic(inv, "base_link", radar.frame_id);
    ASSERT_TRUE(T.has_value()) << radar.frame_id;
    EXPECT_TRUE(samePose(*T, radar.T_br, 1e-9)) << radar.frame_id;
  }
  const auto T_bi = lookupStatic(inv, "base_link", "imu_link");
  ASSERT_TRUE(T_bi.has_value());
  EXPECT_TRUE(samePose(*T_bi, r.options.rig.T_bi, 1e-9));

  // The run pipeline's zero-config rig is the simulated rig.
  static const RunConfig defaults;
  const ResolvedRun run = resolveRun(defaults, inv);
  ASSERT_EQ(run.rig.radars.size(), r.options.rig.radars.size());
  EXPECT_TRUE(samePose(run.rig.T_bi, r.options.rig.T_bi, 1e-9));
}

TEST(SimBag, MessagesReadBackAsSimulated) {
  const SimResult& r = testing::shortLoop();
  const BagInventory inv = inspectBag(written().bag);
  BagInputConfig in;
  in.ground_truth_topic = "auto";
  const BagInputConfig config = resolveInput(inv, in, nullptr);
  BagReader reader(written().bag, config);
  std::size_t n_imu = 0, n_scans = 0, n_gt = 0, n_points = 0;
  Timestamp last = 0;
  bool ordered = true;
  BagMessage m;
  const SimScan* first_nonempty = nullptr;
  for (const SimScan& s : r.scans) {
    if (!s.points.empty()) {
      first_nonempty = &s;
      break;
    }
  }
  ASSERT_NE(first_nonempty, nullptr);
  bool compared = false;
  while (reader.next(&m)) {
    Timestamp t = 0;
    if (const auto* imu = std::get_if<ImuSample>(&m)) {
      t = imu->t;
      if (n_imu == 0) {
        EXPECT_EQ(imu->t, r.imu[0].t);
        EXPECT_LT((imu->accel_i - r.imu[0].accel_i).norm(), 1e-9);
        EXPECT_TRUE(imu->has_orientation);
      }
      ++n_imu;
    } else if (const auto* scan = std::get_if<RadarScan>(&m)) {
      t = scan->t;
      ++n_scans;
      n_points += scan->points.size();
      if (!compared && scan->t == first_nonempty->t && !scan->points.empty()) {
        compared = true;
        ASSERT_EQ(scan->points.size(), first_nonempty->points.size());
        for (std::size_t k = 0; k < scan->points.size(); ++k) {
          EXPECT_LT((scan->points[k].p_r - first_nonempty->points[k].p_r).norm(), 1e-5);
          EXPECT_NEAR(scan->points[k].doppler, first_nonempty->points[k].doppler, 1e-6);
        }
      }
    } else {
      t = std::get<GroundTruthPose>(m).pose.t;
      ++n_gt;
    }
    ordered = ordered && t >= last;
    last = t;
  }
  EXPECT_TRUE(ordered);
  EXPECT_TRUE(compared);
  EXPECT_EQ(n_imu, r.imu.size());
  EXPECT_EQ(n_scans, r.scans.size());
  EXPECT_EQ(n_gt, r.ground_truth.size());
  std::size_t sim_points = 0;
  for (const SimScan& s : r.scans) sim_points += s.points.size();
  EXPECT_EQ(n_points, sim_points);
}

// `mrio sim --baro`: a FluidPressure topic that reads back reading for reading when the run names it,
// and that zero-config discovery reports but does not fuse when it does not.
TEST(SimBag, BarometerTopicReadsBack) {
  SimOptions o = testing::baseOptions("tunnel_loop", 0.1);
  o.rig = selectRadars(o.rig, "front");
  o.baro.enabled = true;
  const SimResult r = simulate(o);
  const SimOutputPaths paths = writeOutputs(r, tempDir().file("baro.bag"));
  const BagInventory inv = inspectBag(paths.bag);
  std::vector<std::string> notes;
  resolveInput(inv, BagInputConfig{}, &notes);
  bool reported = false;
  for (const std::string& n : notes) reported = reported || n.find("barometer: /baro") == 0;
  EXPECT_TRUE(reported) << "discovery does not mention the unused barometer";
  BagInputConfig in;
  in.pressure_topic = "/baro";
  BagReader reader(paths.bag, resolveInput(inv, in, nullptr));
  std::size_t n = 0;
  BagMessage m;
  while (reader.next(&m)) {
    const auto* p = std::get_if<PressureSample>(&m);
    if (!p) continue;
    ASSERT_LT(n, r.pressure.size());
    EXPECT_EQ(p->t, r.pressure[n].t);
    EXPECT_DOUBLE_EQ(p->pressure_pa, r.pressure[n].pressure_pa);
    ++n;
  }
  EXPECT_EQ(n, r.pressure.size());
}

TEST(SimBag, SidecarAndGroundTruthFiles) {
  const SimResult& r = testing::shortLoop();
  const Trajectory gt = readTum(written().tum);
  ASSERT_EQ(gt.size(), r.ground_truth.size());
  EXPECT_EQ(gt.front().t, r.ground_truth.front().t);
  EXPECT_LT((gt.back().T_wb.p - r.ground_truth.back().T_wb.p).norm(), 1e-6);
  std::ifstream in(written().json);
  std::stringstream text;
  text << in.rdbuf();
  const std::string json = text.str();
  for (const char* key :
       {"\"scenario\"", "\"seed\": 7", "\"rig\"", "\"T_bi\"", "\"imu_profile\"", "\"bias_history\"",
        "\"true_start_of_motion_s\"", "\"standstills_s\"", "\"radar_front\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << key;
  }
}

TEST(SimBag, DeterministicForASeed) {
  const SimResult& a = testing::shortLoop();
  const SimResult b = simulate(testing::baseOptions("tunnel_loop", 0.3));
  ASSERT_EQ(a.scans.size(), b.scans.size());
  ASSERT_EQ(a.imu.size(), b.imu.size());
  EXPECT_EQ(a.t0, b.t0);
  for (std::size_t i = 0; i < a.scans.size(); ++i) {
    ASSERT_EQ(a.scans[i].t, b.scans[i].t);
    ASSERT_EQ(a.scans[i].points.size(), b.scans[i].points.size()) << i;
  }
  for (std::size_t i = 0; i < a.scans.size(); ++i) {
    if (a.scans[i].points.empty()) continue;
    for (std::size_t k = 0; k < a.scans[i].points.size(); ++k) {
      EXPECT_EQ(a.scans[i].points[k].p_r, b.scans[i].points[k].p_r);
      EXPECT_EQ(a.scans[i].points[k].doppler, b.scans[i].points[k].doppler);
    }
    break;
  }
  EXPECT_EQ(a.imu.back().accel_i, b.imu.back().accel_i);
  // The written bag has the same message counts.
  const SimOutputPaths pb = writeOutputs(b, tempDir().file("loop_again.bag"));
  const BagInventory ia = inspectBag(written().bag), ib = inspectBag(pb.bag);
  ASSERT_EQ(ia.topics.size(), ib.topics.size());
  for (std::size_t i = 0; i < ia.topics.size(); ++i) {
    EXPECT_EQ(ia.topics[i].topic, ib.topics[i].topic);
    EXPECT_EQ(ia.topics[i].message_count, ib.topics[i].message_count);
  }
  // Another seed is another run.
  const SimResult c = simulate(testing::baseOptions("tunnel_loop", 0.3, 8));
  EXPECT_NE(a.t0, c.t0);
  EXPECT_NE(a.scenario.motion_start, c.scenario.motion_start);
}

TEST(SimBag, RadarSubsets) {
  const SimRig rig = loadSimRig(testing::configPath("rig_six_radar.yaml"));
  ASSERT_EQ(rig.radars.size(), 6u);
  EXPECT_EQ(selectRadars(rig, "all").radars.size(), 6u);
  EXPECT_EQ(selectRadars(rig, "1").radars.front().name, "front");
  EXPECT_EQ(selectRadars(rig, "4").radars.back().name, "right");
  const SimRig two = selectRadars(rig, "rear,R5");
  ASSERT_EQ(two.radars.size(), 2u);
  EXPECT_EQ(two.radars[0].name, "rear");
  EXPECT_EQ(two.radars[1].name, "front_up");
  EXPECT_THROW(selectRadars(rig, "7"), std::invalid_argument);
  EXPECT_THROW(selectRadars(rig, "front,roof"), std::invalid_argument);
  EXPECT_THROW(selectRadars(rig, "front,1"), std::invalid_argument);
  // Boresights as the paper's rig: four in the plane, two tilted 45 deg up front and rear.
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  const double c = std::sqrt(0.5);
  const Eigen::Vector3d expected[6] = {{1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}, {c, 0, c}, {-c, 0, c}};
  for (int i = 0; i < 6; ++i) {
    EXPECT_LT((rig.radars[static_cast<std::size_t>(i)].T_br.q * x - expected[i]).norm(), 1e-9) << i;
    // Radar frame z stays up (no roll about the boresight).
    EXPECT_GT((rig.radars[static_cast<std::size_t>(i)].T_br.q * Eigen::Vector3d::UnitZ()).z(), 0.7) << i;
  }
  EXPECT_LT((rig.T_bi.q * Eigen::Vector3d::UnitZ() + Eigen::Vector3d::UnitZ()).norm(), 1e-9)
      << "IMU mounted upside down";
}

}  // namespace
}  // namespace mrio::sim
