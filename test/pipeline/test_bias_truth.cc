// The bias figures `mrio compare` prints for simulated bags: the sidecar reader and the RMS against
// it, on hand-made files with a known answer.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "common/temp_dir.h"
#include "mrio/pipeline/bias_truth.h"

namespace mrio {
namespace {

void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// t0 = 100 s; truth ramps in the IMU frame; the IMU is mounted upside down (180 deg about x), so
// the body frame flips y and z.
const char* kSidecar = R"({"generator": "mrio sim", "t0_ns": 100000000000,
  "rig": {"imu": {"T_bi": {"translation": [0, 0, 0], "rotation_xyzw": [1, 0, 0, 0]}}},
  "bias_history": {"frame": "imu", "rate_hz": 0.1, "t_s": [0, 10, 20],
    "accel": [[0.1, 0.2, 0.3], [0.2, 0.2, 0.3], [0.3, 0.2, 0.3]],
    "gyro": [[0.001, 0.002, 0.003], [0.001, 0.002, 0.003], [0.001, 0.002, 0.003]]}})";

TEST(BiasTruth, RmsAgainstTheInterpolatedTruthInTheBodyFrame) {
  const test::TempDir tmp("mrio_bias_truth");
  const std::string json = (tmp.path() / "run.json").string(), csv = (tmp.path() / "bias.csv").string();
  write(json, kSidecar);
  std::string error;
  const std::optional<TrueBiasHistory> truth = readSimSidecar(json, &error);
  ASSERT_TRUE(truth.has_value()) << error;
  EXPECT_EQ(truth->t_s.size(), 3u);
  // Rows at 5 s (skipped: before after_s), 15 s and 20 s. At 15 s the truth is (0.25, 0.2, 0.3) in
  // the IMU frame, (0.25, -0.2, -0.3) in the body frame; the estimates are 0.01 off in x, and the
  // gyro 0.001 off in z.
  write(csv,
        "t,bax,bay,baz,sigma_bax,sigma_bay,sigma_baz,bgx,bgy,bgz\n"
        "105.0,9,9,9,0.1,0.1,0.1,9,9,9\n"
        "115.0,0.26,-0.2,-0.3,0.1,0.1,0.1,0.001,-0.002,-0.004\n"
        "120.0,0.31,-0.2,-0.3,0.1,0.1,0.1,0.001,-0.002,-0.004\n");
  const std::optional<BiasErrors> e = biasErrors(csv, *truth, 10.0);
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->samples, 2);
  EXPECT_NEAR(e->accel_rms, 0.01, 1e-9);
  EXPECT_NEAR(e->gyro_rms, 0.001, 1e-9);
  // Nothing after the cut: no figure rather than a zero.
  EXPECT_FALSE(biasErrors(csv, *truth, 30.0).has_value());
  // A malformed row names the file and line.
  write(csv, "t,bax,bay,baz,sigma_bax,sigma_bay,sigma_baz,bgx,bgy,bgz\n115.0,0.26,-0.2\n");
  try {
    biasErrors(csv, *truth, 10.0);
    ADD_FAILURE() << "no throw";
  } catch (const std::runtime_error& ex) {
    EXPECT_NE(std::string(ex.what()).find("bias.csv:2"), std::string::npos) << ex.what();
  }
}

TEST(BiasTruth, OtherJsonIsNotASidecar) {
  const test::TempDir tmp("mrio_bias_truth_other");
  const std::string json = (tmp.path() / "other.json").string();
  write(json, R"({"name": "something else"})");
  std::string error;
  EXPECT_FALSE(readSimSidecar(json, &error).has_value());
  EXPECT_NE(error.find("other.json"), std::string::npos) << error;
  EXPECT_FALSE(readSimSidecar((tmp.path() / "missing.json").string(), &error).has_value());
}

// The second simulator's X.truth.json: t0 in seconds, t_rel, the IMU turned -90 deg about z
// (imu x = body -y, imu y = body x), as tools/scripts/independent_sim.py mounts it.
TEST(BiasTruth, TheSecondSimulatorsTruthFileInTheBodyFrame) {
  const test::TempDir tmp("mrio_bias_truth_second");
  const std::string json = (tmp.path() / "run.truth.json").string(), csv = (tmp.path() / "bias.csv").string();
  write(json, R"({"generator": "tools/scripts/independent_sim.py", "t0": 1700000000,
    "extrinsics": {"imu_link": {"parent": "base_link", "translation": [0, 0, 0],
      "rotation_xyzw": [0.0, 0.0, -0.7071067811865475, 0.7071067811865476]}},
    "bias_history": {"t_rel": [0, 100], "stamp": [1700000000, 1700000100],
      "accel": [[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]], "gyro": [[0.0, 0.002, 0.0], [0.0, 0.002, 0.0]]}})");
  std::string error;
  const std::optional<TrueBiasHistory> truth = readSimSidecar(json, &error);
  ASSERT_TRUE(truth.has_value()) << error;
  // imu x (0.1) is body -y; imu y (0.002) is body x: estimates exactly that at 50 s have no error.
  write(csv,
        "t,bax,bay,baz,sigma_bax,sigma_bay,sigma_baz,bgx,bgy,bgz\n"
        "1700000050.0,0.0,-0.1,0.0,0.1,0.1,0.1,0.002,0.0,0.0\n");
  std::optional<BiasErrors> e = biasErrors(csv, *truth, 10.0);
  ASSERT_TRUE(e.has_value());
  EXPECT_NEAR(e->accel_rms, 0.0, 1e-9);
  EXPECT_NEAR(e->gyro_rms, 0.0, 1e-9);
  // The same figures left in the IMU frame are wrong by the rotation.
  write(csv,
        "t,bax,bay,baz,sigma_bax,sigma_bay,sigma_baz,bgx,bgy,bgz\n"
        "1700000050.0,0.1,0.0,0.0,0.1,0.1,0.1,0.0,0.002,0.0\n");
  e = biasErrors(csv, *truth, 10.0);
  ASSERT_TRUE(e.has_value());
  EXPECT_NEAR(e->accel_rms, 0.1 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(e->gyro_rms, 0.002 * std::sqrt(2.0), 1e-9);
  // Without the IMU's mounting the file is refused, naming it.
  write(
      json,
      R"({"t0": 1, "bias_history": {"t_rel": [0, 1], "accel": [[0,0,0],[0,0,0]], "gyro": [[0,0,0],[0,0,0]]}})");
  EXPECT_FALSE(readSimSidecar(json, &error).has_value());
  EXPECT_NE(error.find("run.truth.json"), std::string::npos) << error;
  EXPECT_NE(error.find("imu_link"), std::string::npos) << error;
}

}  // namespace
}  // namespace mrio
