// The live node's ordering of interleaved topics (ROS-free, so tested without a master).
#include <gtest/gtest.h>

#include "mrio/drivers/live_merger.h"

namespace mrio {
namespace {

ImuSample imuAt(double t) {
  ImuSample s;
  s.t = fromSeconds(t);
  return s;
}
RadarScan scanAt(double t, int radar) {
  RadarScan s;
  s.t = fromSeconds(t);
  s.radar_id = radar;
  return s;
}
std::vector<Timestamp> popAll(LiveMerger& m, bool drain = false) {
  std::vector<Timestamp> out;
  BagMessage msg;
  while (drain ? m.drain(&msg) : m.pop(&msg)) out.push_back(messageTime(msg));
  return out;
}
std::vector<Timestamp> at(std::initializer_list<double> seconds) {
  std::vector<Timestamp> out;
  for (double s : seconds) out.push_back(fromSeconds(s));
  return out;
}

TEST(LiveMerger, ReleasesInTimeOrderOnceEveryStreamIsPast) {
  LiveMerger m(2, 1.0);  // stream 0: IMU, stream 1: a radar arriving late
  for (double t : {0.00, 0.01, 0.02, 0.03}) m.push(0, imuAt(t));
  EXPECT_TRUE(popAll(m).empty()) << "the radar has not spoken: nothing may go yet";
  m.push(1, scanAt(0.015, 0));
  EXPECT_EQ(popAll(m), at({0.00, 0.01, 0.015})) << "held back what the radar may still precede";
  m.push(1, scanAt(0.05, 0));
  EXPECT_EQ(popAll(m), at({0.02, 0.03}));
  EXPECT_EQ(popAll(m, true), at({0.05}));
}

TEST(LiveMerger, ASilentStreamDoesNotStallTheOthers) {
  LiveMerger m(2, 0.3);
  for (int k = 0; k <= 50; ++k) m.push(0, imuAt(0.01 * k));  // 0 .. 0.5 s, the radar silent
  const std::vector<Timestamp> out = popAll(m);
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out.back(), fromSeconds(0.2)) << "released up to newest - max_delay";
  EXPECT_TRUE(std::is_sorted(out.begin(), out.end()));
}

TEST(LiveMerger, DropsWhatArrivesAfterItsTimeWasReleased) {
  LiveMerger m(2, 0.1);
  m.push(0, imuAt(0.0));
  m.push(0, imuAt(1.0));
  EXPECT_EQ(popAll(m), at({0.0}));
  EXPECT_TRUE(m.push(1, scanAt(0.5, 0))) << "later than anything released: still in time";
  EXPECT_EQ(popAll(m), at({0.5}));
  EXPECT_FALSE(m.push(1, scanAt(0.4, 0))) << "0.5 already went to the estimator";
  EXPECT_EQ(m.dropped(), 1);
  EXPECT_EQ(popAll(m, true), at({1.0}));
  EXPECT_THROW(m.push(2, imuAt(2.0)), std::out_of_range);
  EXPECT_THROW(LiveMerger(0, 0.1), std::invalid_argument);
}

TEST(LiveMerger, EqualStampsKeepArrivalOrderAndASilentStreamWaitsOnlyMaxDelay) {
  LiveMerger m(3, 0.5);  // stream 2 never speaks
  m.push(0, imuAt(1.0));
  m.push(1, scanAt(1.0, 0));
  m.push(1, scanAt(1.0, 1));
  EXPECT_TRUE(popAll(m).empty()) << "stream 2 could still precede 1.0";
  m.push(0, imuAt(1.5));
  BagMessage msg;
  ASSERT_TRUE(m.pop(&msg));
  EXPECT_TRUE(std::holds_alternative<ImuSample>(msg)) << "equal stamps: arrival order";
  ASSERT_TRUE(m.pop(&msg));
  EXPECT_EQ(std::get<RadarScan>(msg).radar_id, 0);
  ASSERT_TRUE(m.pop(&msg));
  EXPECT_EQ(std::get<RadarScan>(msg).radar_id, 1);
  EXPECT_FALSE(m.pop(&msg)) << "1.5 waits for stream 2 until 2.0 arrives somewhere";
  EXPECT_TRUE(m.push(1, scanAt(1.0, 2))) << "equal to the released time: still accepted";
  ASSERT_TRUE(m.pop(&msg));
  EXPECT_EQ(std::get<RadarScan>(msg).radar_id, 2);
}

TEST(LiveMerger, AClockJumpAheadIsRejectedNotReleasingEverything) {
  LiveMerger m(2, 0.3, 10.0);
  m.push(0, imuAt(100.0));
  m.push(1, scanAt(100.0, 0));
  EXPECT_FALSE(m.push(1, scanAt(5000.0, 0))) << "a glitch 4900 s ahead";
  EXPECT_EQ(m.ahead(), 1);
  m.push(0, imuAt(100.1));
  EXPECT_EQ(popAll(m), at({100.0, 100.0})) << "100.1 still waits for the radar";
  EXPECT_TRUE(m.push(1, scanAt(100.05, 0)));
  EXPECT_EQ(m.dropped(), 0);
  EXPECT_THROW(LiveMerger(1, 0.5, 0.2), std::invalid_argument);
}

}  // namespace
}  // namespace mrio
