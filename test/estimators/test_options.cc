// The estimators' options through the strict YAML visitor: every error names the file and the full
// key path, valid files load, the shipped config's estimator sections are valid.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "common/temp_dir.h"
#include "mrio/config/yaml_reader.h"
#include "mrio/estimators/factory/factory.h"
#include "mrio/estimators/mapping/radar_map.h"

namespace mrio {
namespace {

// Loads `yaml` as the file `path` into EstimatorSettings the way the run config does.
EstimatorSettings load(YamlSection root) {
  EstimatorSettings s;
  YamlReadVisitor v(root);
  v.section("estimators", [&](OptionsVisitor& sub) { visitOptions(sub, s); });
  root.finish();
  return s;
}

// The ConfigError message for `yaml` written to a file, or "" when it loads.
std::string errorOf(const std::string& path, const std::string& yaml) {
  std::ofstream(path) << yaml;
  try {
    load(YamlSection::loadFile(path));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(EstimatorOptions, UnknownKeyNamesFileAndFullKeyPath) {
  const std::string path = test::testFilePath("typo.yaml");
  const std::string msg = errorOf(path, "estimators:\n  mrio_ekf:\n    stage1:\n      accel_noisee: 0.03\n");
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("'estimators.mrio_ekf.stage1.accel_noisee'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not a known key"), std::string::npos) << msg;
  // One level up, and at the top.
  EXPECT_NE(errorOf(path, "estimators:\n  mrio_ekf:\n    stage3: {}\n").find("'estimators.mrio_ekf.stage3'"),
            std::string::npos);
  EXPECT_NE(errorOf(path, "estimators:\n  mrio_ekff: {}\n").find("'estimators.mrio_ekff'"),
            std::string::npos);
  EXPECT_NE(errorOf(path, "estimatorz: {}\n").find("'estimatorz'"), std::string::npos);
}

TEST(EstimatorOptions, MistypedValueNamesKeyAndValue) {
  const std::string path = test::testFilePath("mistyped.yaml");
  std::string msg = errorOf(path, "estimators:\n  mrio_ekf:\n    stage1:\n      accel_noise: abc\n");
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("'estimators.mrio_ekf.stage1.accel_noise'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'abc'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("number"), std::string::npos) << msg;
  msg = errorOf(path, "estimators:\n  mrio_ekf:\n    ego_velocity:\n      min_points: 4.5\n");
  EXPECT_NE(msg.find("'estimators.mrio_ekf.ego_velocity.min_points'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("integer"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'4.5'"), std::string::npos) << msg;
  msg = errorOf(path, "estimators:\n  mrio_ekf:\n    output_imu_rate: maybe\n");
  EXPECT_NE(msg.find("'estimators.mrio_ekf.output_imu_rate'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'maybe'"), std::string::npos) << msg;
  msg = errorOf(path, "estimators:\n  mrio_ekf:\n    stage1: 3\n");
  EXPECT_NE(msg.find("'estimators.mrio_ekf.stage1'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("mapping"), std::string::npos) << msg;
}

TEST(EstimatorOptions, WrongChoiceListsTheAllowedValues) {
  const std::string path = test::testFilePath("choice.yaml");
  std::string msg = errorOf(path, "estimators:\n  mrio_ekf:\n    stage2:\n      mode: 4d\n");
  EXPECT_NE(msg.find("'estimators.mrio_ekf.stage2.mode'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[2d, 3d]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'4d'"), std::string::npos) << msg;
  msg = errorOf(path, "estimators:\n  mrio_ekf:\n    ego_velocity:\n      method: lsq\n");
  EXPECT_NE(msg.find("[least_squares, total_least_squares, ransac, errors_in_variables]"), std::string::npos)
      << msg;
  msg = errorOf(path, "estimators:\n  mrio_ekf:\n    heading_source: compass\n");
  EXPECT_NE(msg.find("[gyro, ahrs]"), std::string::npos) << msg;
}

TEST(EstimatorOptions, ValidFileLoadsAndKeepsDefaultsOfAbsentKeys) {
  const std::string path = test::testFilePath("valid.yaml");
  std::ofstream(path) << "estimators:\n"
                         "  mrio_ekf:\n"
                         "    slot_window_s: 0.02\n"
                         "    heading_source: ahrs\n"
                         "    ego_velocity:\n"
                         "      method: ransac\n"
                         "      min_points: 8\n"
                         "      ransac_seed: 7\n"
                         "    stage1:\n"
                         "      accel_noise: 0.03\n"
                         "    stage2:\n"
                         "      mode: 2d\n"
                         "    standstill:\n"
                         "      window_s: 0.5\n";
  const EstimatorSettings s = load(YamlSection::loadFile(path));
  const MrioEkfOptions& o = s.mrio_ekf;
  EXPECT_DOUBLE_EQ(o.slot_window_s, 0.02);
  EXPECT_EQ(o.heading_source, "ahrs");
  EXPECT_EQ(o.ego_velocity.method, EgoVelocityMethod::kRansac);
  EXPECT_EQ(o.ego_velocity.min_points, 8);
  EXPECT_EQ(o.ego_velocity.ransac_seed, 7u);
  EXPECT_DOUBLE_EQ(o.stage1.accel_noise, 0.03);
  EXPECT_EQ(o.stage2.mode, "2d");
  EXPECT_DOUBLE_EQ(o.standstill.window_s, 0.5);
  // Untouched defaults.
  const MrioEkfOptions d;
  EXPECT_DOUBLE_EQ(o.stage1.gyro_noise, d.stage1.gyro_noise);
  EXPECT_DOUBLE_EQ(o.ego_velocity.doppler_sigma, d.ego_velocity.doppler_sigma);
  EXPECT_EQ(o.validate(), "");
  // An empty file is all defaults.
  const EstimatorSettings e = load(YamlSection::loadString("", "empty"));
  EXPECT_EQ(e.mrio_ekf.stage2.mode, d.stage2.mode);
}

// The echo visitor writes every field of the same list (the run summary's effective configuration).
TEST(EstimatorOptions, JsonEchoListsEveryField) {
  EstimatorSettings s;
  s.mrio_ekf.stage2.mode = "2d";
  JsonEchoVisitor echo;
  visitOptions(echo, s);
  const std::string json = echo.str();
  EXPECT_EQ(json.front(), '{');
  EXPECT_NE(json.find("\"mrio_ekf\": {"), std::string::npos) << json;
  EXPECT_NE(json.find("\"mode\": \"2d\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"method\": \"least_squares\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"velocity_sigma_offset\": 0.04"), std::string::npos) << json;
  EXPECT_NE(json.find("\"init_static_s\": 0.5"), std::string::npos) << json;
}

// The shipped configuration's estimators and map sections load through the same visitors.
TEST(EstimatorOptions, ShippedConfigSectionsAreValid) {
  YamlSection root = YamlSection::loadFile(std::string(MRIO_SOURCE_DIR) + "/config/ti_mmwave_demo.yaml");
  EstimatorSettings s;
  MapOptions map;
  YamlReadVisitor v(root);
  v.section("estimators", [&](OptionsVisitor& sub) { visitOptions(sub, s); });
  v.section("map", [&](OptionsVisitor& sub) { visitOptions(sub, map); });
  EXPECT_EQ(s.mrio_ekf.stage2.mode, "3d");
  EXPECT_DOUBLE_EQ(map.voxel_size, 0.1);
  EXPECT_EQ(s.mrio_ekf.validate(), "");
}

}  // namespace
}  // namespace mrio
