// The TI mmWave UART parser on a real IWR6843 capture (Area Scanner demo, SDK 3.5) and on frames
// built here in the out-of-box demo's layout.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>
#include <vector>

#include "common/shared_data.h"
#include "mrio/drivers/ti_mmwave_uart.h"

namespace mrio {
namespace {

using Bytes = std::vector<std::uint8_t>;

std::string capturePath() { return test::sharedFile("data/uart/iwr6843_area_scanner_capture.bin"); }

Bytes readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(in)), {});
}

std::vector<TiUartFrame> parseAll(TiMmwaveUartParser& parser) {
  std::vector<TiUartFrame> out;
  TiUartFrame f;
  while (parser.next(&f)) out.push_back(f);
  return out;
}

std::vector<TiUartFrame> feedAndParse(TiMmwaveUartParser& parser, const Bytes& bytes) {
  parser.feed(bytes.data(), bytes.size());
  return parseAll(parser);
}

void put32(Bytes& b, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) b.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
}
void putFloat(Bytes& b, float f) {
  std::uint32_t v;
  std::memcpy(&v, &f, 4);
  put32(b, v);
}

// An out-of-box demo frame (40-byte header): TLV 1 with Cartesian points in the sensor's axes
// (x right, y boresight, z up), TLV 7 with their SNR, padded to a multiple of 32 bytes.
Bytes outOfBoxFrame(std::uint32_t number, const std::vector<Eigen::Vector4f>& xyzd,
                    const std::vector<std::int16_t>& snr) {
  Bytes tlvs;
  put32(tlvs, 1);
  put32(tlvs, static_cast<std::uint32_t>(16 * xyzd.size()));
  for (const Eigen::Vector4f& p : xyzd)
    for (int k = 0; k < 4; ++k) putFloat(tlvs, p[k]);
  put32(tlvs, 7);
  put32(tlvs, static_cast<std::uint32_t>(4 * snr.size()));
  for (const std::int16_t s : snr) {
    tlvs.push_back(static_cast<std::uint8_t>(s & 0xff));
    tlvs.push_back(static_cast<std::uint8_t>((s >> 8) & 0xff));
    tlvs.push_back(0);  // noise
    tlvs.push_back(0);
  }
  std::uint32_t total = 40 + static_cast<std::uint32_t>(tlvs.size());
  total = (total + 31) / 32 * 32;
  Bytes b = {0x02, 0x01, 0x04, 0x03, 0x06, 0x05, 0x08, 0x07};
  for (const std::uint32_t v : {0x03060000u, total, 0xA6843u, number, 1000u * number,
                                static_cast<std::uint32_t>(xyzd.size()), 2u, 0u})
    put32(b, v);
  b.insert(b.end(), tlvs.begin(), tlvs.end());
  b.resize(total, 0);
  return b;
}

TEST(TiUart, RealCaptureParsesEveryFrame) {
  MRIO_SKIP_WITHOUT(capturePath());
  const Bytes bytes = readBytes(capturePath());
  TiMmwaveUartParser parser;
  const std::vector<TiUartFrame> frames = feedAndParse(parser, bytes);
  // The capture holds 331 contiguous frames (shared README); every byte belongs to one.
  ASSERT_EQ(frames.size(), 331u);
  EXPECT_EQ(parser.stats().bytes_skipped, 0u);
  EXPECT_EQ(parser.stats().frames_damaged, 0u);
  int wraps = 0;
  std::size_t points = 0;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const TiUartFrame& f = frames[k];
    EXPECT_EQ(f.frame_number, k + 1);
    EXPECT_EQ(f.header_bytes, 44u);  // the Area Scanner's header, so TLV 1 is spherical
    EXPECT_TRUE(f.spherical);
    EXPECT_EQ(f.points.size(), f.num_detected_obj);
    EXPECT_TRUE(f.points.empty() || f.has_snr) << "frame " << f.frame_number;
    points += f.points.size();
    for (const RadarPoint& p : f.points) {
      // Measured: 0.14-10.98 m, SNR 15-47.7 dB, |Doppler| <= 2.06 m/s. A wrong unit (degrees for
      // radians, a field shifted by 4 bytes) puts these far off.
      EXPECT_GT(p.p_r.norm(), 0.05);
      EXPECT_LT(p.p_r.norm(), 12.0);
      EXPECT_GT(p.intensity, 10.0);
      EXPECT_LT(p.intensity, 60.0);
      EXPECT_LT(std::abs(p.doppler), 5.0);
      // The demo reports azimuths within +-90 deg (measured: 68 of 7250 points at the edge), so
      // every point lies in front of the sensor or beside it.
      EXPECT_GT(p.p_r.x(), -1e-6);
    }
    for (const RadarPoint& p : f.static_points) {
      // Static points (TLV 8, Cartesian): measured 0.3-3.4 m along the boresight, Doppler 0.
      EXPECT_GT(p.p_r.x(), 0.2);
      EXPECT_LT(p.p_r.x(), 4.0);
      EXPECT_EQ(p.doppler, 0.0);
    }
    if (k > 0) {
      if (f.time_cpu_cycles < frames[k - 1].time_cpu_cycles) ++wraps;
      // 10 Hz at the R4F's 200 MHz, across the counter's wraps (measured 93-109 ms).
      const double dt = tiCyclesToSeconds(frames[k - 1].time_cpu_cycles, f.time_cpu_cycles, 200e6);
      EXPECT_NEAR(dt, 0.1, 0.02) << "frame " << f.frame_number;
    }
  }
  EXPECT_GE(wraps, 1);  // 33 s of frames; the counter wraps every 21.5 s
  EXPECT_GT(points, 3000u);
}

TEST(TiUart, AnyChunkingGivesTheSameFrames) {
  MRIO_SKIP_WITHOUT(capturePath());
  const Bytes bytes = readBytes(capturePath());
  TiMmwaveUartParser whole;
  const std::vector<TiUartFrame> expected = feedAndParse(whole, bytes);
  TiMmwaveUartParser chunked;
  std::mt19937 rng(3);
  std::vector<TiUartFrame> got;
  for (std::size_t at = 0; at < bytes.size();) {
    const std::size_t n = std::min<std::size_t>(bytes.size() - at, 1 + rng() % 700);
    chunked.feed(bytes.data() + at, n);
    at += n;
    const std::vector<TiUartFrame> some = parseAll(chunked);
    got.insert(got.end(), some.begin(), some.end());
  }
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    EXPECT_EQ(got[k].frame_number, expected[k].frame_number);
    ASSERT_EQ(got[k].points.size(), expected[k].points.size());
    for (std::size_t i = 0; i < got[k].points.size(); ++i)
      EXPECT_EQ(got[k].points[i].p_r, expected[k].points[i].p_r);
  }
}

TEST(TiUart, ResynchronisesAfterGarbageAndADamagedFrame) {
  MRIO_SKIP_WITHOUT(capturePath());
  Bytes bytes = readBytes(capturePath());
  TiMmwaveUartParser clean;
  const std::vector<TiUartFrame> expected = feedAndParse(clean, bytes);
  // Line noise before the first frame (a port opened mid-stream), and frame 10's packet length
  // overwritten.
  Bytes noisy(123, 0x5a);
  noisy.insert(noisy.end(), bytes.begin(), bytes.end());
  std::size_t start = 123;
  for (int k = 0; k < 9; ++k) {
    std::uint32_t total;
    std::memcpy(&total, noisy.data() + start + 12, 4);
    start += total;
  }
  const std::uint32_t bogus = 50000;
  std::memcpy(noisy.data() + start + 12, &bogus, 4);
  TiMmwaveUartParser parser;
  const std::vector<TiUartFrame> got = feedAndParse(parser, noisy);
  ASSERT_EQ(got.size(), expected.size() - 1);
  EXPECT_EQ(got[8].frame_number, 9u);
  EXPECT_EQ(got[9].frame_number, 11u);  // 10 is lost, 11 on are found again
  EXPECT_EQ(got.back().frame_number, expected.back().frame_number);
  EXPECT_GE(parser.stats().bytes_skipped, 123u);
  EXPECT_GE(parser.stats().frames_damaged, 1u);
  // Fed frame by frame, as from a serial port, the damaged length does not hold up frame 11: the
  // next magic word shows it is wrong before 50000 bytes have come.
  TiMmwaveUartParser live;
  std::size_t at = 0, frames_seen = 0;
  for (std::uint32_t k = 0; k < 12; ++k) {
    std::uint32_t total = 0;
    if (k == 0) {
      total = 123;
    } else {
      std::memcpy(&total, bytes.data() + (at - 123) + 12, 4);  // the undamaged copy's length
    }
    live.feed(noisy.data() + at, total);
    at += total;
    frames_seen += parseAll(live).size();
  }
  EXPECT_EQ(frames_seen, 10u);  // frames 1-9, and 11 as soon as it has come
}

TEST(TiUart, OutOfBoxDemoFramesAreCartesianInTheSensorsAxes) {
  // The sensor's x right, y boresight, z up; MRIO's radar frame x boresight, y left, z up.
  const Bytes frame = outOfBoxFrame(7, {{1.0f, 2.0f, 0.5f, -0.25f}, {-0.5f, 4.0f, 0.0f, 0.0f}}, {123, 250});
  Bytes two = frame;
  const Bytes second = outOfBoxFrame(8, {}, {});
  two.insert(two.end(), second.begin(), second.end());
  TiMmwaveUartParser parser;
  const std::vector<TiUartFrame> frames = feedAndParse(parser, two);
  ASSERT_EQ(frames.size(), 2u);
  const TiUartFrame& f = frames[0];
  EXPECT_EQ(f.header_bytes, 40u);
  EXPECT_FALSE(f.spherical);
  EXPECT_EQ(f.frame_number, 7u);
  ASSERT_EQ(f.points.size(), 2u);
  EXPECT_TRUE(f.points[0].p_r.isApprox(Eigen::Vector3d(2.0, -1.0, 0.5)));
  EXPECT_TRUE(f.points[1].p_r.isApprox(Eigen::Vector3d(4.0, 0.5, 0.0)));
  EXPECT_DOUBLE_EQ(f.points[0].doppler, -0.25);
  EXPECT_NEAR(f.points[0].intensity, 12.3, 1e-9);
  EXPECT_NEAR(f.points[1].intensity, 25.0, 1e-9);
  EXPECT_TRUE(frames[1].points.empty());
  // The same bytes read as spherical (range, azimuth, elevation) are another cloud.
  TiUartOptions o;
  o.point_format = "spherical";
  TiMmwaveUartParser spherical(o);
  const std::vector<TiUartFrame> s = feedAndParse(spherical, frame);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_NEAR(s[0].points[0].p_r.norm(), 1.0, 1e-6);  // range 1 m
  // Azimuth +2 rad is towards the sensor's +x (right): MRIO's y is negative.
  EXPECT_LT(s[0].points[0].p_r.y(), 0.0);
  EXPECT_NEAR(std::asin(s[0].points[0].p_r.z()), 0.5, 1e-6);  // elevation 0.5 rad
  o.point_format = "polar";
  EXPECT_THROW(TiMmwaveUartParser{o}, std::invalid_argument);
}

}  // namespace
}  // namespace mrio
