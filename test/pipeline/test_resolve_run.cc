// What the pipeline tells the user when a bag does not say enough: an IMU without frame_id next to
// an unused IMU frame in /tf_static, several pose topics for the optional ground truth, clouds
// whose Doppler field has another name, a run without states, and bags of the same
// name compared together. Tiny bags written with BagWriter.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include "common/temp_dir.h"
#include "mrio/drivers/bag_writer.h"
#include "mrio/pipeline/compare.h"
#include "mrio/pipeline/run_config.h"
#include "mrio/pipeline/run_pipeline.h"

namespace mrio {
namespace {

namespace fs = std::filesystem;

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE((haystack).find(needle), std::string::npos) << (haystack)

struct BagSpec {
  std::string body_frame = "base_link";  ///< the parent of both sensor frames in /tf_static
  std::string imu_frame = "imu_link";
  bool tf_imu = true;                ///< /tf_static has base_link -> imu_link (180 deg about x)
  std::string doppler = "velocity";  ///< the cloud's Doppler field name
  bool second_pose_topic = false;    ///< a second PoseStamped topic beside /ground_truth/pose
  double duration_s = 2.0;
};

// A rig at rest: IMU at 100 Hz, one radar at 10 Hz seeing four static points, ground truth at 10 Hz.
void writeBag(const std::string& path, const BagSpec& spec) {
  BagWriter w(path);
  const Timestamp t0 = fromSeconds(1000.0);
  Pose3 T_bi;
  T_bi.q = Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0);  // upside down: identity would be wrong
  Pose3 T_br;
  T_br.p = {0.5, 0.0, 0.2};
  if (spec.tf_imu)
    w.writeTfStatic(t0, {{spec.body_frame, "imu_link"}, {spec.body_frame, "radar_front"}}, {T_bi, T_br});
  else
    w.writeTfStatic(t0, {{spec.body_frame, "radar_front"}}, {T_br});
  CloudLayout layout;
  layout.doppler_field = spec.doppler;
  std::vector<RadarPoint> points;
  for (int k = 0; k < 4; ++k) {
    RadarPoint p;
    p.p_r = {5.0, -3.0 + 2.0 * k, 0.5 * (k % 2)};
    p.intensity = 20.0;
    points.push_back(p);
  }
  const int n = static_cast<int>(std::lround(spec.duration_s * 100.0));
  for (int i = 0; i <= n; ++i) {
    const Timestamp t = t0 + fromSeconds(0.01 * i);
    ImuSample imu;
    imu.t = t;
    imu.accel_i = {0.0, 0.0, -9.81};  // upside down: gravity reaction along -z of the IMU
    w.writeImu("/imu", spec.imu_frame, imu, static_cast<std::uint32_t>(i));
    if (i % 10 == 0) {
      w.writePose("/ground_truth/pose", "odom", t, Pose3{});
      if (spec.second_pose_topic) w.writePose("/mavros/local_position/pose", "map", t, Pose3{});
      w.writeCloud("/radar/points", "radar_front", t, points, layout, static_cast<std::uint32_t>(i / 10));
    }
  }
  w.close();
}

// tmp/name written from the default spec as `edit` changes it.
std::string bagWith(const test::TempDir& tmp, const std::string& name,
                    const std::function<void(BagSpec&)>& edit = {}) {
  BagSpec spec;
  if (edit) edit(spec);
  writeBag(tmp.file(name), spec);
  return tmp.file(name);
}

// The message resolveRun throws for the bag, or "(resolved)".
std::string resolveError(const RunConfig& config, const std::string& bag,
                         const std::string& ground_truth_option = kGroundTruthOptionConfig) {
  try {
    resolveRun(config, inspectBag(bag), ground_truth_option);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(resolved)";
}

TEST(ResolveRun, ImuWithoutFrameIdNextToAnUnusedImuFrameFails) {
  const test::TempDir tmp("mrio_resolve");
  const std::string bag = bagWith(tmp, "imu_frame_empty.bag", [](BagSpec& s) { s.imu_frame = ""; });
  // Identity here would put the upside-down IMU the right way up (the audit bag ended 27 m off).
  const std::string msg = resolveError(RunConfig{}, bag);
  EXPECT_CONTAINS(msg, "/imu have an empty frame_id");
  EXPECT_CONTAINS(msg, "imu_link");
  EXPECT_CONTAINS(msg, "imu.frame_id");
  EXPECT_CONTAINS(msg, "imu.T_bi");
  // The fix the message suggests works: the frame named in the config gives the 180 deg extrinsic.
  RunConfig config;
  config.imu_frame = "imu_link";
  const ResolvedRun r = resolveRun(config, inspectBag(bag));
  // 180 deg about x is q = (w 0, x +-1); the bag stores float64, so only rounding separates them.
  EXPECT_NEAR(std::abs(r.rig.T_bi.q.x()), 1.0, 1e-9);
}

TEST(ResolveRun, ImuWithoutFrameIdAndNoImuFrameIsAssumedAtTheBody) {
  const test::TempDir tmp("mrio_resolve");
  const std::string bag = bagWith(tmp, "imu_frame_empty_no_tf.bag", [](BagSpec& s) {
    s.imu_frame = "";
    s.tf_imu = false;
  });
  const ResolvedRun r = resolveRun(RunConfig{}, inspectBag(bag));
  EXPECT_NEAR(r.rig.T_bi.q.w(), 1.0, 1e-12);
  std::string notes;
  for (const std::string& n : r.notes) notes += n + "\n";
  // The note says what was assumed and why, not that '' is the body frame.
  EXPECT_CONTAINS(notes, "identity assumed (the Imu messages on /imu have an empty frame_id");
}

// A tree rooted at another body frame (base_footprint -> imu_link, radar_front) and no base_link
// anywhere: with no body_frame in the config, the root every sensor frame hangs from is the body,
// said in a note and echoed in the effective config; the extrinsics come from it. A body_frame the
// config names is kept, and a missing one is still an error naming it.
TEST(ResolveRun, WithoutBaseLinkTheSensorsTreeRootIsTheBodyFrame) {
  const test::TempDir tmp("mrio_resolve");
  const std::string bag = bagWith(tmp, "footprint.bag", [](BagSpec& s) { s.body_frame = "base_footprint"; });
  const ResolvedRun r = resolveRun(RunConfig{}, inspectBag(bag));
  EXPECT_EQ(r.body_frame, "base_footprint");
  EXPECT_NEAR(std::abs(r.rig.T_bi.q.x()), 1.0, 1e-9);  // the upside-down IMU, from base_footprint
  ASSERT_EQ(r.rig.radars.size(), 1u);
  EXPECT_NEAR(r.rig.radars[0].T_br.p.x(), 0.5, 1e-9);
  std::string notes;
  for (const std::string& n : r.notes) notes += n + "\n";
  EXPECT_CONTAINS(notes, "body frame: 'base_footprint', the root of the /tf_static tree");
  EXPECT_CONTAINS(effectiveConfigJson(RunConfig{}, r), "\"body_frame\": \"base_footprint\"");
  RunConfig named = loadRunConfigFromString("body_frame: base_link\n", "run.yaml");
  const std::string msg = resolveError(named, bag);
  EXPECT_CONTAINS(msg, "not linked to body frame 'base_link'");
  // With base_link in /tf_static the default stays.
  const std::string usual = bagWith(tmp, "usual.bag");
  EXPECT_EQ(resolveRun(RunConfig{}, inspectBag(usual)).body_frame, "base_link");
}

TEST(ResolveRun, SeveralPoseTopicsNameTheCandidatesAndTheOption) {
  const test::TempDir tmp("mrio_resolve");
  const std::string bag = bagWith(tmp, "two_poses.bag", [](BagSpec& s) { s.second_pose_topic = true; });
  RunConfig config;
  config.input.ground_truth_topic = "auto";
  std::string msg = resolveError(config, bag);
  EXPECT_CONTAINS(msg, "(/ground_truth/pose, /mavros/local_position/pose)");
  EXPECT_CONTAINS(msg, "set input.ground_truth_topic in the config");
  // compare passes its own flag's wording.
  msg = resolveError(config, bag, "pass --gt-topic with one of them");
  EXPECT_CONTAINS(msg, "pass --gt-topic with one of them");
  config.input.ground_truth_topic = "/ground_truth/pose";
  EXPECT_EQ(resolveRun(config, inspectBag(bag)).input.ground_truth_topic, "/ground_truth/pose");
}

TEST(ResolveRun, CloudsWithAnotherDopplerNameListTheirFieldsAndTheKey) {
  const test::TempDir tmp("mrio_resolve");
  const std::string bag =
      bagWith(tmp, "radial_velocity.bag", [](BagSpec& s) { s.doppler = "radial_velocity"; });
  const std::string msg = resolveError(RunConfig{}, bag);
  EXPECT_CONTAINS(msg, "/radar/points");
  EXPECT_CONTAINS(msg, "radial_velocity");
  EXPECT_CONTAINS(msg, "doppler_field");
  // The key the message names resolves it.
  const RunConfig config = loadRunConfigFromString(
      "radars:\n  - topic: /radar/points\n    doppler_field: radial_velocity\n", "r.yaml");
  EXPECT_EQ(resolveRun(config, inspectBag(bag)).input.radars.at(0).doppler_field, "radial_velocity");
}

TEST(RunBag, ARunWithoutStatesFailsSayingWhatReachedTheEstimator) {
  const test::TempDir tmp("mrio_resolve");
  // Shorter than the 0.5 s standstill dead-reckoning waits for (init_static_s), after its 0.4 s
  // detector window: it never initialises, so it outputs nothing, though the bag is fine.
  const std::string bag = bagWith(tmp, "too_short.bag", [](BagSpec& s) { s.duration_s = 0.3; });
  RunRequest req;
  req.bag = bag;
  req.config.estimator = "dead-reckoning";
  req.out_dir = tmp.file("run");
  const RunResult r = runBag(req);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.states, 0);
  // 0.3 s at 10 Hz, both ends included: 4 scans.
  EXPECT_CONTAINS(r.error, "no states: dead-reckoning output nothing (4 radar scans reached it over 0.3 s");
  std::ifstream sum(r.summary_path);
  std::stringstream text;
  text << sum.rdbuf();
  EXPECT_CONTAINS(text.str(), "\"ok\": false");
}

TEST(CompareRuns, BagsOfTheSameNameRunInTheirOwnFolders) {
  const test::TempDir tmp("mrio_resolve");
  fs::create_directories(tmp.path() / "a");
  fs::create_directories(tmp.path() / "b");
  const std::string a = bagWith(tmp, "a/x.bag");
  // b fails (no states, see above), a does not: results must not mix.
  const std::string b = bagWith(tmp, "b/x.bag", [](BagSpec& s) { s.duration_s = 0.3; });
  CompareRequest req;
  req.bags = {a, b};
  req.estimators = {"dead-reckoning"};
  req.out_dir = tmp.file("out");
  req.jobs = 2;
  const std::vector<CompareRow> rows = compareRuns(req);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].run_dir, tmp.file("out/a_x/dead-reckoning"));
  EXPECT_EQ(rows[1].run_dir, tmp.file("out/b_x/dead-reckoning"));
  EXPECT_EQ(rowFailure(rows[0]), "");
  EXPECT_CONTAINS(rowFailure(rows[1]), "no states");
  for (const CompareRow& r : rows) {
    std::ifstream sum(fs::path(r.run_dir) / "summary.json");
    std::stringstream text;
    text << sum.rdbuf();
    EXPECT_CONTAINS(text.str(), "\"bag\": \"" + r.bag + "\"");
  }
}

}  // namespace
}  // namespace mrio
