#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <stdexcept>
#include <string>

#include "common/temp_dir.h"
#include "mrio/core/so3.h"
#include "mrio/core/trajectory.h"

namespace mrio {
namespace {

void writeText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// Runs readTum on `text` and returns the error message (empty when it parsed).
std::string readError(const std::string& path, const std::string& text) {
  writeText(path, text);
  try {
    readTum(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

StampedPose makePose(Timestamp t, double x, double y, double z, double roll, double pitch, double yaw) {
  StampedPose p;
  p.t = t;
  p.T_wb.p = {x, y, z};
  p.T_wb.q = Eigen::Quaterniond(rotationFromRpy(roll, pitch, yaw));
  return p;
}

TEST(TrajectoryTum, RoundTripKeepsNanosecondTimes) {
  Trajectory traj;
  traj.push_back(makePose(1'700'000'000'123'456'789LL, 1.5, -2.25, 0.125, 0.1, -0.2, 3.0));
  traj.push_back(makePose(1'700'000'000'123'456'790LL, 1234.567890123, 0.0, -1e-6, 0.0, 0.0, -3.1));
  traj.push_back(makePose(1'700'000'001'000'000'001LL, -0.5, 42.0, 7.0, -1.0, 1.2, 0.7));
  traj.push_back(makePose(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0));
  traj.push_back(makePose(-1'500'000'000LL, 1.0, 2.0, 3.0, 0.0, 0.0, 1.0));
  const std::string path = test::testFilePath("roundtrip.tum");
  writeTum(path, traj);
  const Trajectory back = readTum(path);
  ASSERT_EQ(back.size(), traj.size());
  for (std::size_t i = 0; i < traj.size(); ++i) {
    EXPECT_EQ(back[i].t, traj[i].t) << "pose " << i;
    EXPECT_LT((back[i].T_wb.p - traj[i].T_wb.p).norm(), 1e-8) << "pose " << i;
    EXPECT_LT(back[i].T_wb.q.angularDistance(traj[i].T_wb.q), 1e-8) << "pose " << i;
  }
}

TEST(TrajectoryTum, LineFormat) {
  StampedPose p;
  p.t = 1'700'000'000'000'000'005LL;
  p.T_wb.p = {1.0, -2.0, 0.5};
  EXPECT_EQ(tumLine(p),
            "1700000000.000000005 1.000000000 -2.000000000 0.500000000 0.000000000 0.000000000 0.000000000 "
            "1.000000000");
}

TEST(TrajectoryTum, SkipsCommentsAndBlankLinesAndAcceptsCrlfAndCommas) {
  const std::string path = test::testFilePath("comments.tum");
  writeText(path,
            "# timestamp tx ty tz qx qy qz qw\n"
            "\n"
            "   \t\n"
            "1.0 1 2 3 0 0 0 1\r\n"
            "2.000000001,4,5,6,0,0,0.70710678,0.70710678  # inline comment\n"
            "+3 -1 -2 -3 0 0 0 1\n");
  const Trajectory traj = readTum(path);
  ASSERT_EQ(traj.size(), 3u);
  EXPECT_EQ(traj[0].t, 1'000'000'000LL);
  EXPECT_EQ(traj[1].t, 2'000'000'001LL);
  EXPECT_EQ(traj[2].t, 3'000'000'000LL);
  EXPECT_DOUBLE_EQ(traj[1].T_wb.p.y(), 5.0);
  EXPECT_NEAR(yawOf(traj[1].T_wb.q), M_PI / 2.0, 1e-7);
  EXPECT_NEAR(traj[1].T_wb.q.norm(), 1.0, 1e-12);  // normalised on read
}

TEST(TrajectoryTum, TimestampParsing) {
  const std::string path = test::testFilePath("times.tum");
  writeText(path,
            "1700000000.1234567894 0 0 0 0 0 0 1\n"  // rounds down
            "1700000000.1234567895 0 0 0 0 0 0 1\n"  // rounds up
            "1e3 0 0 0 0 0 0 1\n"
            "-0.25 0 0 0 0 0 0 1\n"
            ".5 0 0 0 0 0 0 1\n");
  const Trajectory traj = readTum(path);
  ASSERT_EQ(traj.size(), 5u);
  EXPECT_EQ(traj[0].t, 1'700'000'000'123'456'789LL);
  EXPECT_EQ(traj[1].t, 1'700'000'000'123'456'790LL);
  EXPECT_EQ(traj[2].t, 1'000'000'000'000LL);
  EXPECT_EQ(traj[3].t, -250'000'000LL);
  EXPECT_EQ(traj[4].t, 500'000'000LL);
}

TEST(TrajectoryTum, MalformedLineNamesFileAndLine) {
  const std::string path = test::testFilePath("bad.tum");
  const std::string good = "# header\n1.0 0 0 0 0 0 0 1\n";
  struct Case {
    std::string line;
    std::string expect;
  };
  const Case cases[] = {
      {"2.0 0 0 0 0 0 1\n", "expected 8 values"},
      {"2.0 0 0 0 0 0 0 1 9\n", "got 9"},
      {"2.0 0 abc 0 0 0 0 1\n", "'abc'"},
      {"2.0 0 0 0 0 0 0 nan\n", "qw"},
      {"2.0 0 0 0 0 0 0 1e999\n", "qw"},
      {"2.0s 0 0 0 0 0 0 1\n", "timestamp"},
      {"2.0 0 0 0 0 0 0 0\n", "norm"},
      {"2.0 0 0 0 1 2 3 4\n", "norm"},
  };
  for (const Case& c : cases) {
    const std::string msg = readError(path, good + c.line + "3.0 0 0 0 0 0 0 1\n");
    EXPECT_NE(msg.find(path + ":3:"), std::string::npos) << c.line << " -> " << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.line << " -> " << msg;
  }
}

TEST(TrajectoryTum, MissingFileNamesFile) {
  const std::string path = test::testFilePath("does_not_exist.tum");
  try {
    readTum(path);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(TrajectoryTum, WriteToUnwritablePathThrows) {
  const std::string path = test::testFilePath("no_such_dir") + "/out.tum";
  EXPECT_THROW(writeTum(path, Trajectory{}), std::runtime_error);
}

TEST(TrajectoryTum, EmptyFileGivesEmptyTrajectory) {
  const std::string path = test::testFilePath("empty.tum");
  writeText(path, "# only a comment\n");
  EXPECT_TRUE(readTum(path).empty());
}

}  // namespace
}  // namespace mrio
