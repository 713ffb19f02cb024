// Strict YAML configuration: YamlSection and YamlReadVisitor. Every error is a ConfigError naming the
// file and the full key path.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "common/temp_dir.h"
#include "mrio/config/yaml_reader.h"
#include "mrio/core/options_visitor.h"

namespace mrio {
namespace {

std::string writeFile(const std::string& name, const std::string& text) {
  const std::string path = test::testFilePath(name);
  std::ofstream(path) << text;
  return path;
}

// A nested options tree shaped like the real one (estimators.mrio_ekf.stage1.*), so the tests here do
// not depend on the estimators library.
struct Stage {
  double accel_noise = 0.02;
  int window = 5;
  bool enabled = true;
  std::string mode = "3d";
  std::string label = "x";
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};
struct Tree {
  Stage stage1;
  double slot = 0.025;
};
void visitOptions(OptionsVisitor& v, Stage& s) {
  v.field("accel_noise", s.accel_noise);
  v.field("window", s.window);
  v.field("enabled", s.enabled);
  v.choice("mode", s.mode, {"2d", "3d"});
  v.field("label", s.label);
  v.field("offset", s.offset);
}
void visitOptions(OptionsVisitor& v, Tree& t) {
  v.section("stage1", [&](OptionsVisitor& s) { visitOptions(s, t.stage1); });
  v.field("slot", t.slot);
}

// Loads root.estimators.mrio_ekf into a Tree through the visitor, finishing every level.
Tree loadTree(YamlSection root) {
  Tree t;
  YamlReadVisitor v(root);
  v.section("estimators", [&](OptionsVisitor& e) {
    e.section("mrio_ekf", [&](OptionsVisitor& m) { visitOptions(m, t); });
  });
  root.finish();
  return t;
}

std::string loadError(const std::string& path) {
  try {
    loadTree(YamlSection::loadFile(path));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE((haystack).find(needle), std::string::npos) << (haystack)

TEST(YamlConfig, UnknownKeyNamesFileAndFullKeyPath) {
  const std::string path =
      writeFile("typo.yaml", "estimators:\n  mrio_ekf:\n    stage1:\n      accel_noisee: 0.1\n");
  const std::string msg = loadError(path);
  EXPECT_CONTAINS(msg, path + ": key 'estimators.mrio_ekf.stage1.accel_noisee'");
  EXPECT_CONTAINS(msg, "not a known key");
  // At the top level, and in the middle.
  EXPECT_CONTAINS(loadError(writeFile("top.yaml", "estimator: {}\n")), "key 'estimator' ");
  EXPECT_CONTAINS(loadError(writeFile("mid.yaml", "estimators:\n  mrio_ekf:\n    slott: 1\n")),
                  "key 'estimators.mrio_ekf.slott'");
}

TEST(YamlConfig, MistypedValueNamesKeyAndBadValue) {
  std::string msg =
      loadError(writeFile("num.yaml", "estimators:\n  mrio_ekf:\n    stage1:\n      accel_noise: abc\n"));
  EXPECT_CONTAINS(msg, "key 'estimators.mrio_ekf.stage1.accel_noise' expected a number, got 'abc'");
  EXPECT_CONTAINS(msg, "num.yaml");
  msg = loadError(writeFile("int.yaml", "estimators:\n  mrio_ekf:\n    stage1:\n      window: 2.5\n"));
  EXPECT_CONTAINS(msg, "'estimators.mrio_ekf.stage1.window' expected an integer, got '2.5'");
  msg =
      loadError(writeFile("bool.yaml", "estimators:\n  mrio_ekf:\n    stage1:\n      enabled: sometimes\n"));
  EXPECT_CONTAINS(msg, "'estimators.mrio_ekf.stage1.enabled' expected true or false, got 'sometimes'");
  msg = loadError(writeFile("seq.yaml", "estimators:\n  mrio_ekf:\n    slot: [1, 2]\n"));
  EXPECT_CONTAINS(msg, "'estimators.mrio_ekf.slot' expected a number, got a sequence");
  msg = loadError(writeFile("str.yaml", "estimators:\n  mrio_ekf:\n    stage1:\n      label: {a: 1}\n"));
  EXPECT_CONTAINS(msg, "'estimators.mrio_ekf.stage1.label' expected a string, got a mapping");
  msg = loadError(writeFile("vec.yaml", "estimators:\n  mrio_ekf:\n    stage1:\n      offset: [1, 2]\n"));
  EXPECT_CONTAINS(msg, "'estimators.mrio_ekf.stage1.offset' expected a list of 3 numbers");
  msg = loadError(writeFile("vec2.yaml", "estimators:\n  mrio_ekf:\n    stage1:\n      offset: [1, x, 3]\n"));
  EXPECT_CONTAINS(msg, "'estimators.mrio_ekf.stage1.offset' element 1 is not a number: 'x'");
  msg = loadError(writeFile("sec.yaml", "estimators:\n  mrio_ekf:\n    stage1: 5\n"));
  EXPECT_CONTAINS(msg, "'estimators.mrio_ekf.stage1' expected a mapping, got '5'");
}

TEST(YamlConfig, WrongChoiceListsTheAllowedValues) {
  const std::string msg =
      loadError(writeFile("choice.yaml", "estimators:\n  mrio_ekf:\n    stage1:\n      mode: 4d\n"));
  EXPECT_CONTAINS(msg, "key 'estimators.mrio_ekf.stage1.mode' must be one of [2d, 3d], got '4d'");
}

TEST(YamlConfig, MissingRequiredKeyIsNamed) {
  YamlSection root = YamlSection::loadString("radar:\n  name: front\n", "rig.yaml");
  YamlSection radar = root.section("radar");
  std::string topic;
  try {
    radar.require("topic", topic);
    ADD_FAILURE() << "no throw";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "rig.yaml: key 'radar.topic' is missing");
  }
  std::string name;
  radar.require("name", name);
  EXPECT_EQ(name, "front");
}

TEST(YamlConfig, ValidFileLoadsAndAbsentKeysKeepDefaults) {
  const std::string path = writeFile("valid.yaml",
                                     "# a comment\n"
                                     "estimators:\n"
                                     "  mrio_ekf:\n"
                                     "    slot: 0.01\n"
                                     "    stage1:\n"
                                     "      accel_noise: 1.5e-2\n"
                                     "      window: -3\n"
                                     "      enabled: false\n"
                                     "      mode: 2d\n"
                                     "      label: \"front left\"\n"
                                     "      offset: [0.1, -2, 3e-1]\n");
  const Tree t = loadTree(YamlSection::loadFile(path));
  EXPECT_DOUBLE_EQ(t.slot, 0.01);
  EXPECT_DOUBLE_EQ(t.stage1.accel_noise, 0.015);
  EXPECT_EQ(t.stage1.window, -3);
  EXPECT_FALSE(t.stage1.enabled);
  EXPECT_EQ(t.stage1.mode, "2d");
  EXPECT_EQ(t.stage1.label, "front left");
  EXPECT_EQ(t.stage1.offset, Eigen::Vector3d(0.1, -2.0, 0.3));
  // Absent sections and keys keep their defaults.
  const Tree d = loadTree(YamlSection::loadString("estimators:\n  mrio_ekf:\n    slot: 0.02\n", "partial"));
  EXPECT_DOUBLE_EQ(d.slot, 0.02);
  EXPECT_DOUBLE_EQ(d.stage1.accel_noise, Stage{}.accel_noise);
  EXPECT_EQ(d.stage1.mode, "3d");
  // An empty document and an explicitly empty section are all defaults; a null string clears it.
  EXPECT_DOUBLE_EQ(loadTree(YamlSection::loadString("", "empty")).slot, 0.025);
  EXPECT_DOUBLE_EQ(loadTree(YamlSection::loadString("estimators:\n", "null")).slot, 0.025);
  EXPECT_EQ(loadTree(YamlSection::loadString("estimators:\n  mrio_ekf:\n    stage1:\n      label: ~\n", "n"))
                .stage1.label,
            "");
}

TEST(YamlConfig, SyntaxErrorsAndBadFilesNameTheFile) {
  const std::string path = writeFile("syntax.yaml", "estimators:\n  mrio_ekf: [1, 2\n");
  const std::string msg = loadError(path);
  EXPECT_CONTAINS(msg, path + ": YAML syntax error at line");
  EXPECT_CONTAINS(loadError(writeFile("list.yaml", "- a\n- b\n")), "the top level must be a mapping");
  EXPECT_CONTAINS(loadError("/nonexistent/mrio.yaml"), "/nonexistent/mrio.yaml: cannot open");
  // yaml-cpp stops at 500 levels and calls it "bad file"; the error says what is wrong instead.
  EXPECT_CONTAINS(loadError(writeFile("deep.yaml", "estimator: " + std::string(2000, '['))),
                  "deep.yaml: YAML nested too deeply (500 levels)");
}

TEST(YamlConfig, SequencesNameTheElement) {
  YamlSection root =
      YamlSection::loadString("radars:\n  - topic: /a\n  - topic: /b\n    extra: 1\n  - 3\n", "radars.yaml");
  try {
    root.sequence("radars");
    ADD_FAILURE() << "no throw";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "radars.yaml: key 'radars[2]' expected a mapping");
  }
  YamlSection ok =
      YamlSection::loadString("radars:\n  - topic: /a\n  - topic: /b\n    extra: 1\n", "radars.yaml");
  std::vector<YamlSection> radars = ok.sequence("radars");
  ASSERT_EQ(radars.size(), 2u);
  std::string topic;
  radars[1].require("topic", topic);
  EXPECT_EQ(topic, "/b");
  EXPECT_EQ(radars[1].path("extra"), "radars[1].extra");
  try {
    radars[1].finish();
    ADD_FAILURE() << "no throw";
  } catch (const ConfigError& e) {
    EXPECT_CONTAINS(std::string(e.what()), "key 'radars[1].extra' is not a known key");
  }
  EXPECT_TRUE(ok.sequence("absent").empty());
  YamlSection scalar = YamlSection::loadString("radars: 3\n", "r.yaml");
  EXPECT_THROW(scalar.sequence("radars"), ConfigError);
}

// has() and reading do not invent keys: asking for an absent key leaves finish() happy and the file
// unchanged for the next reader.
TEST(YamlConfig, AskingForAbsentKeysDoesNotAddThem) {
  YamlSection root = YamlSection::loadString("a: 1\n", "x.yaml");
  EXPECT_FALSE(root.has("b"));
  double b = 7.0;
  root.read("b", b);
  EXPECT_EQ(b, 7.0);
  double a = 0.0;
  root.read("a", a);
  EXPECT_EQ(a, 1.0);
  EXPECT_NO_THROW(root.finish());
  YamlSection s = root.section("c");  // absent section: empty, path kept
  EXPECT_EQ(s.path("d"), "c.d");
  EXPECT_NO_THROW(s.finish());
  EXPECT_NO_THROW(root.finish());
}

TEST(YamlConfig, Vector4AndSectionsOfSections) {
  YamlSection root = YamlSection::loadString("pose:\n  q: [0, 0, 0, 1]\n  bad: [0, 0, 1]\n", "p.yaml");
  YamlSection pose = root.section("pose");
  Eigen::Vector4d q = Eigen::Vector4d::Zero();
  pose.read("q", q);
  EXPECT_EQ(q, Eigen::Vector4d(0, 0, 0, 1));
  try {
    pose.read("bad", q);
    ADD_FAILURE() << "no throw";
  } catch (const ConfigError& e) {
    EXPECT_CONTAINS(std::string(e.what()), "key 'pose.bad' expected a list of 4 numbers");
  }
  EXPECT_EQ(pose.file(), "p.yaml");
}

TEST(JsonEcho, WritesNestedFieldsAndEscapes) {
  Tree t;
  t.stage1.label = "a \"quoted\"\nline";
  t.stage1.offset = {1.0, -0.5, 2.0};
  JsonEchoVisitor echo;
  visitOptions(echo, t);
  EXPECT_EQ(echo.str(),
            "{\"stage1\": {\"accel_noise\": 0.02, \"window\": 5, \"enabled\": true, \"mode\": \"3d\", "
            "\"label\": \"a \\\"quoted\\\"\\nline\", \"offset\": [1, -0.5, 2]}, \"slot\": 0.025}");
  EXPECT_EQ(jsonNumber(std::nan("")), "null");
  EXPECT_EQ(jsonEscape(std::string(1, '\x01')), "\"\\u0001\"");
}

}  // namespace
}  // namespace mrio
