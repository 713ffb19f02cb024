// The run configuration: strict loading of the whole file (input, imu, radars, estimators, map), every
// error a ConfigError naming the file and the full key path; the shipped config loads.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "mrio/config/yaml_reader.h"
#include "mrio/pipeline/run_config.h"

namespace mrio {
namespace {

// The message of the ConfigError loading `yaml` as file "run.yaml" throws, or "" when it loads.
std::string errorOf(const std::string& yaml) {
  try {
    loadRunConfigFromString(yaml, "run.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE((haystack).find(needle), std::string::npos) << (haystack)

const char* kRadar =
    "radars:\n"
    "  - topic: /radar/front\n"
    "    T_br:\n"
    "      translation: [0.3, 0.0, 0.1]\n"
    "      rotation_xyzw: [0, 0, 0, 1]\n";

TEST(RunConfig, ShippedConfigLoads) {
  const std::string path = std::string(MRIO_SOURCE_DIR) + "/config/ti_mmwave_demo.yaml";
  const RunConfig c = loadRunConfig(path);
  EXPECT_EQ(c.source, path);
  EXPECT_EQ(c.input.imu_topic, "/sensor_platform/imu");
  EXPECT_EQ(c.input.pressure_topic, "/sensor_platform/baro");
  EXPECT_EQ(c.imu_frame, "base_link");
  ASSERT_EQ(c.radars.size(), 1u);
  const RadarSetup& r = c.radars[0];
  EXPECT_EQ(r.name, "right");
  EXPECT_EQ(r.input.topic, "/ti_mmwave/radar_scan_pcl");
  EXPECT_EQ(r.input.trigger_topic, "/sensor_platform/radar_right/trigger");
  EXPECT_EQ(r.input.doppler_field, "velocity");
  ASSERT_TRUE(r.T_br.has_value());
  EXPECT_LT((r.T_br->p - Eigen::Vector3d(0.03, 0.03, -0.06)).norm(), 1e-12);
  // rotation_xyzw [-0.918681230966, 0.386946837458, 0.071757109422, 0.033880048171]: x, y, z, w.
  EXPECT_NEAR(r.T_br->q.x(), -0.918681230966, 1e-9);
  EXPECT_NEAR(r.T_br->q.w(), 0.033880048171, 1e-9);
  ASSERT_TRUE(r.filter.has_value());
  EXPECT_DOUBLE_EQ(r.filter->inner_radius, 0.25);
  EXPECT_DOUBLE_EQ(r.filter->outer_radius, 10.0);
  EXPECT_EQ(c.estimator, "mrio-ekf");
  EXPECT_EQ(c.estimators.mrio_ekf.stage2.mode, "3d");
  EXPECT_DOUBLE_EQ(c.map.voxel_size, 0.1);
}

TEST(RunConfig, EmptyConfigIsAllDefaults) {
  const RunConfig c = loadRunConfigFromString("", "empty.yaml");
  EXPECT_EQ(c.source, "empty.yaml");
  EXPECT_EQ(c.input.pressure_topic, "");  // no barometer unless configured
  EXPECT_TRUE(c.radars.empty());
  EXPECT_FALSE(c.T_bi.has_value());
  EXPECT_EQ(c.body_frame, "base_link");
  EXPECT_EQ(c.estimator, "mrio-ekf");
}

TEST(RunConfig, UnknownKeysNameFileAndFullPath) {
  std::string msg = errorOf("estimators:\n  mrio_ekf:\n    stage1:\n      accel_noisee: 0.03\n");
  EXPECT_CONTAINS(msg, "run.yaml: key 'estimators.mrio_ekf.stage1.accel_noisee' is not a known key");
  EXPECT_CONTAINS(errorOf("radar:\n  - topic: /a\n"), "run.yaml: key 'radar' is not a known key");
  EXPECT_CONTAINS(errorOf("input:\n  imu_topik: /imu\n"), "key 'input.imu_topik'");
  EXPECT_CONTAINS(errorOf("input:\n  pressure_topik: /baro\n"), "key 'input.pressure_topik'");
  EXPECT_CONTAINS(errorOf("imu:\n  frame: imu_link\n"), "key 'imu.frame'");
  EXPECT_CONTAINS(errorOf("radar_defaults:\n  inner_radiuss: 0.3\n"), "key 'radar_defaults.inner_radiuss'");
  EXPECT_CONTAINS(errorOf("map:\n  voxel: 0.2\n"), "key 'map.voxel'");
  EXPECT_CONTAINS(errorOf(std::string(kRadar) + "    trigger_topik: /t\n"), "key 'radars[0].trigger_topik'");
  EXPECT_CONTAINS(errorOf(std::string(kRadar) + "    filter:\n      outer: 5\n"),
                  "key 'radars[0].filter.outer'");
  EXPECT_CONTAINS(errorOf("imu:\n  T_bi:\n    translation: [0, 0, 0]\n    rotation_xyzw: [0, 0, 0, 1]\n    "
                          "scale: 1\n"),
                  "key 'imu.T_bi.scale'");
}

TEST(RunConfig, MistypedValuesNameKeyAndValue) {
  EXPECT_CONTAINS(errorOf("input:\n  reorder_window_s: abc\n"),
                  "run.yaml: key 'input.reorder_window_s' expected a number, got 'abc'");
  EXPECT_CONTAINS(errorOf(std::string(kRadar) + "    time_offset_s: soon\n"),
                  "key 'radars[0].time_offset_s' expected a number, got 'soon'");
  EXPECT_CONTAINS(errorOf("radar_defaults:\n  outer_radius: far\n"),
                  "key 'radar_defaults.outer_radius' expected a number, got 'far'");
  EXPECT_CONTAINS(
      errorOf("radars:\n  - topic: /a\n    T_br:\n      translation: [0, 0]\n      rotation_xyzw: "
              "[0, 0, 0, 1]\n"),
      "key 'radars[0].T_br.translation' expected a list of 3 numbers");
  EXPECT_CONTAINS(errorOf("map:\n  enabled: yesplease\n"), "key 'map.enabled' expected true or false");
  EXPECT_CONTAINS(errorOf("radars: /radar\n"), "key 'radars' expected a list");
}

TEST(RunConfig, MissingRequiredKeysAreNamed) {
  EXPECT_CONTAINS(errorOf("radars:\n  - name: front\n"), "run.yaml: key 'radars[0].topic' is missing");
  EXPECT_CONTAINS(errorOf("radars:\n  - topic: /a\n    T_br:\n      rotation_xyzw: [0, 0, 0, 1]\n"),
                  "key 'radars[0].T_br.translation' is missing");
  EXPECT_CONTAINS(errorOf("imu:\n  T_bi:\n    translation: [0, 0, 0]\n"),
                  "key 'imu.T_bi.rotation_xyzw' is missing");
}

TEST(RunConfig, WrongChoicesListTheAllowedValues) {
  EXPECT_CONTAINS(errorOf("estimators:\n  mrio_ekf:\n    stage2:\n      mode: 4d\n"),
                  "key 'estimators.mrio_ekf.stage2.mode' must be one of [2d, 3d], got '4d'");
  EXPECT_CONTAINS(
      errorOf("estimators:\n  mrio_ekf:\n    ego_velocity:\n      method: lsq\n"),
      "must be one of [least_squares, total_least_squares, ransac, errors_in_variables], got 'lsq'");
}

TEST(RunConfig, InvalidValuesAreRejectedNamingTheKey) {
  EXPECT_CONTAINS(
      errorOf("radars:\n  - topic: /a\n    T_br:\n      translation: [0, 0, 0]\n      rotation_xyzw: "
              "[0, 0, 1, 1]\n"),
      "key 'radars[0].T_br.rotation_xyzw' must be a unit quaternion");
  EXPECT_CONTAINS(errorOf("radars:\n  - topic: /a\n  - topic: /a\n"),
                  "key 'radars[1].topic' names a topic used by another radar");
  EXPECT_CONTAINS(
      errorOf(std::string(kRadar) + "    filter:\n      inner_radius: 5\n      outer_radius: 2\n"),
      "radars[0].filter");
  EXPECT_CONTAINS(errorOf("input:\n  reorder_window_s: -1\n"), "key 'input.reorder_window_s' must be >= 0");
  std::string msg = errorOf("estimators:\n  mrio_ekf:\n    stage1:\n      accel_noise: -1\n");
  EXPECT_CONTAINS(msg, "run.yaml: estimators.mrio_ekf");
  EXPECT_CONTAINS(msg, "stage1");
  EXPECT_CONTAINS(errorOf("map:\n  voxel_size: -0.1\n"), "run.yaml: map.voxel_size must be >= 0");
  // Every estimator's options are checked at load time, not when the estimator is built.
  EXPECT_CONTAINS(errorOf("estimators:\n  mrio_window:\n    window_s: -2\n"),
                  "run.yaml: estimators.mrio_window: window_s must be in (0, 60] s");
  EXPECT_CONTAINS(
      errorOf("estimators:\n  mrio_window:\n    robust_loss: tukey\n"),
      "key 'estimators.mrio_window.robust_loss' must be one of [none, huber, cauchy], got 'tukey'");
  EXPECT_CONTAINS(
      errorOf("estimators:\n  mrio_window:\n    front_end:\n      stage1:\n        gyro_noise: 0\n"),
      "run.yaml: estimators.mrio_window: front_end: ");
}

TEST(RunConfig, RadarsInheritTheDefaultFilterAndKeepTheirOwnFields) {
  const RunConfig c = loadRunConfigFromString(
      "radar_defaults:\n"
      "  inner_radius: 0.5\n"
      "  max_abs_doppler: 4.0\n"
      "radars:\n"
      "  - topic: /a\n"
      "    time_offset_s: 0.012\n"
      "  - topic: /b\n"
      "    name: rear\n"
      "    frame_id: radar_rear\n"
      "    filter:\n"
      "      outer_radius: 6.0\n",
      "run.yaml");
  EXPECT_DOUBLE_EQ(c.radar_filter.inner_radius, 0.5);
  EXPECT_DOUBLE_EQ(c.radar_filter.max_abs_doppler, 4.0);
  ASSERT_EQ(c.radars.size(), 2u);
  EXPECT_FALSE(c.radars[0].filter.has_value());  // uses radar_defaults at resolution
  EXPECT_FALSE(c.radars[0].T_br.has_value());    // from /tf_static at resolution
  EXPECT_DOUBLE_EQ(c.radars[0].time_offset_s, 0.012);
  EXPECT_EQ(c.radars[0].input.time_offset, fromSeconds(0.012));  // applied by the driver
  ASSERT_TRUE(c.radars[1].filter.has_value());
  EXPECT_DOUBLE_EQ(c.radars[1].filter->inner_radius, 0.5);  // inherited
  EXPECT_DOUBLE_EQ(c.radars[1].filter->outer_radius, 6.0);  // its own
  EXPECT_DOUBLE_EQ(c.radars[1].filter->max_abs_doppler, 4.0);
  EXPECT_EQ(c.radars[1].name, "rear");
  EXPECT_EQ(c.radars[1].frame_id, "radar_rear");
}

TEST(RunConfig, PressureTopicIsReadAndEchoed) {
  const RunConfig c = loadRunConfigFromString("input:\n  pressure_topic: /baro\n", "run.yaml");
  EXPECT_EQ(c.input.pressure_topic, "/baro");
  ResolvedRun resolved;
  resolved.input = c.input;
  EXPECT_CONTAINS(effectiveConfigJson(c, resolved), "\"pressure_topic\": \"/baro\"");
  EXPECT_CONTAINS(errorOf("input:\n  pressure_topic: [a, b]\n"), "key 'input.pressure_topic'");
}

// A misspelt estimator name in the file is a mistyped value like any other: it should fail at load
// time naming the file and the key, not later in the factory without either.
TEST(RunConfig, UnknownEstimatorNameIsAConfigError) {
  const std::string msg = errorOf("estimator: mrio-kalman\n");
  EXPECT_CONTAINS(msg, "run.yaml: key 'estimator'");
  EXPECT_CONTAINS(msg, "mrio-ekf");
}

}  // namespace
}  // namespace mrio
