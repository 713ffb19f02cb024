// PointCloud2 decoding on raw bytes: layouts, validation messages, and random inputs.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>

#include "../../drivers/rosbag/pointcloud_decode.h"

namespace mrio::detail {
namespace {

using ::testing::HasSubstr;

template <typename T>
void put(std::vector<std::uint8_t>& data, std::size_t at, T value, bool big_endian = false) {
  std::uint8_t bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if (big_endian) {
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
  }
  std::memcpy(data.data() + at, bytes, sizeof(T));
}

// The shared bag's layout: x@0 y@4 z@8 intensity@16 velocity@20, point_step 32.
CloudBuffer tiLayout(const std::vector<std::uint8_t>& data, std::uint32_t width) {
  CloudBuffer c;
  c.fields = {{"x", 0, kFloat32, 1},
              {"y", 4, kFloat32, 1},
              {"z", 8, kFloat32, 1},
              {"intensity", 16, kFloat32, 1},
              {"velocity", 20, kFloat32, 1}};
  c.width = width;
  c.height = 1;
  c.point_step = 32;
  c.row_step = 32 * width;
  c.data = data.data();
  c.size = data.size();
  return c;
}

std::vector<std::uint8_t> tiData(std::uint32_t width) {
  std::vector<std::uint8_t> data(32 * width, 0);
  for (std::uint32_t i = 0; i < width; ++i) {
    put<float>(data, 32 * i + 0, 1.0f + i);
    put<float>(data, 32 * i + 4, -2.0f);
    put<float>(data, 32 * i + 8, 0.5f);
    put<float>(data, 32 * i + 16, 10.0f * i);
    put<float>(data, 32 * i + 20, -0.1249f * i);
  }
  return data;
}

std::string errorOf(const CloudBuffer& c, const CloudFieldNames& names = {}) {
  try {
    decodePointCloud(c, names, "bag b.bag: topic /r", "t=12.000000000");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(PointCloudDecode, DecodesTheTiLayout) {
  const auto data = tiData(3);
  const DecodedCloud out = decodePointCloud(tiLayout(data, 3), {}, "w", "t");
  ASSERT_EQ(out.points.size(), 3u);
  EXPECT_EQ(out.nonfinite, 0);
  EXPECT_DOUBLE_EQ(out.points[2].p_r.x(), 3.0);
  EXPECT_DOUBLE_EQ(out.points[2].p_r.y(), -2.0);
  EXPECT_DOUBLE_EQ(out.points[2].p_r.z(), 0.5);
  EXPECT_DOUBLE_EQ(out.points[2].intensity, 20.0);
  EXPECT_DOUBLE_EQ(out.points[2].doppler, static_cast<double>(-0.1249f * 2));
}

TEST(PointCloudDecode, EveryDatatypeAndBothEndians) {
  for (bool big : {false, true}) {
    CloudBuffer c;
    c.fields = {{"x", 0, kInt8, 1},         {"y", 1, kUint8, 1},   {"z", 2, kInt16, 1},
                {"doppler", 4, kUint16, 1}, {"snr", 8, kInt32, 1}, {"u", 12, kUint32, 1},
                {"f", 16, kFloat32, 1},     {"d", 24, kFloat64, 1}};
    std::vector<std::uint8_t> data(32, 0);
    put<std::int8_t>(data, 0, -5, big);
    put<std::uint8_t>(data, 1, 200, big);
    put<std::int16_t>(data, 2, -1234, big);
    put<std::uint16_t>(data, 4, 54321, big);
    put<std::int32_t>(data, 8, -100000, big);
    put<std::uint32_t>(data, 12, 4000000000u, big);
    put<float>(data, 16, 1.5f, big);
    put<double>(data, 24, -2.25, big);
    c.width = 1;
    c.height = 1;
    c.point_step = 32;
    c.row_step = 32;
    c.is_bigendian = big;
    c.data = data.data();
    c.size = data.size();
    DecodedCloud out = decodePointCloud(c, {}, "w", "t");
    ASSERT_EQ(out.points.size(), 1u);
    EXPECT_EQ(out.points[0].p_r.x(), -5.0);
    EXPECT_EQ(out.points[0].p_r.y(), 200.0);
    EXPECT_EQ(out.points[0].p_r.z(), -1234.0);
    EXPECT_EQ(out.points[0].doppler, 54321.0);
    EXPECT_EQ(out.points[0].intensity, -100000.0);
    // Other fields by configured names.
    out = decodePointCloud(c, {"u", "f"}, "w", "t");
    EXPECT_EQ(out.points[0].doppler, 4000000000.0);
    EXPECT_EQ(out.points[0].intensity, 1.5);
    out = decodePointCloud(c, {"d", ""}, "w", "t");
    EXPECT_EQ(out.points[0].doppler, -2.25);
  }
}

TEST(PointCloudDecode, RowPaddingAndHeight) {
  // Two rows of two points, row_step padded to 80 bytes.
  CloudBuffer c;
  c.fields = {
      {"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1}, {"velocity", 12, kFloat32, 1}};
  c.width = 2;
  c.height = 2;
  c.point_step = 16;
  c.row_step = 80;
  std::vector<std::uint8_t> data(160, 0xff);  // padding is garbage (NaN patterns)
  for (int r = 0; r < 2; ++r) {
    for (int k = 0; k < 2; ++k) {
      for (int f = 0; f < 4; ++f) put<float>(data, 80 * r + 16 * k + 4 * f, static_cast<float>(10 * r + k));
    }
  }
  c.data = data.data();
  c.size = data.size();
  const DecodedCloud out = decodePointCloud(c, {}, "w", "t");
  ASSERT_EQ(out.points.size(), 4u);
  EXPECT_EQ(out.points[3].p_r.x(), 11.0);
  EXPECT_EQ(out.points[3].doppler, 11.0);
  EXPECT_EQ(out.points[3].intensity, 0.0);  // no intensity field
}

TEST(PointCloudDecode, DropsNonFinitePoints) {
  auto data = tiData(4);
  put<float>(data, 32 * 1 + 0, std::numeric_limits<float>::quiet_NaN());
  put<float>(data, 32 * 2 + 20, std::numeric_limits<float>::infinity());
  const DecodedCloud out = decodePointCloud(tiLayout(data, 4), {}, "w", "t");
  EXPECT_EQ(out.points.size(), 2u);
  EXPECT_EQ(out.nonfinite, 2);
}

TEST(PointCloudDecode, EmptyCloudWithoutFieldsIsEmpty) {
  CloudBuffer c;
  const DecodedCloud out = decodePointCloud(c, {}, "w", "t");
  EXPECT_TRUE(out.points.empty());
}

TEST(PointCloudDecode, ErrorsNameFieldAndTime) {
  auto data = tiData(2);
  CloudBuffer c = tiLayout(data, 2);
  c.fields[4].offset = 30;
  EXPECT_EQ(
      errorOf(c),
      "bag b.bag: topic /r: field 'velocity' at offset 30 (FLOAT32) exceeds point_step 32 at t=12.000000000");

  c = tiLayout(data, 2);
  c.size -= 1;
  EXPECT_THAT(errorOf(c), HasSubstr("data size 63 does not match row_step 64 * height 1 = 64"));

  c = tiLayout(data, 2);
  c.row_step = 32;
  c.size = 32;
  EXPECT_THAT(errorOf(c), HasSubstr("row_step 32 is smaller than width 2 * point_step 32"));

  c = tiLayout(data, 2);
  c.fields.erase(c.fields.begin() + 1);
  EXPECT_THAT(errorOf(c), HasSubstr("missing field 'y' (fields present: x, z, intensity, velocity)"));

  c = tiLayout(data, 2);
  c.fields.pop_back();
  EXPECT_THAT(errorOf(c), HasSubstr("missing Doppler field (one of velocity, doppler, v_doppler_mps)"));
  EXPECT_THAT(errorOf(tiLayout(data, 2), {"radial_speed", ""}),
              HasSubstr("missing Doppler field 'radial_speed'"));
  // An intensity field the config names but the cloud lacks: an error, not a gate silently off.
  EXPECT_THAT(
      errorOf(tiLayout(data, 2), {"", "snr_db"}),
      HasSubstr("no intensity field 'snr_db' (the config's intensity_field); fields present: x, y, z, "
                "intensity, velocity"));

  c = tiLayout(data, 2);
  c.fields[0].datatype = 9;
  EXPECT_THAT(errorOf(c), HasSubstr("field 'x' has unsupported datatype 9"));

  c = tiLayout(data, 2);
  c.fields.push_back({"normal", 24, kFloat32, 3});
  EXPECT_THAT(errorOf(c), HasSubstr("field 'normal' at offset 24 (FLOAT32 x3) exceeds point_step 32"));
}

TEST(PointCloudDecode, HugeDimensionsAreRejectedNotAllocated) {
  CloudBuffer c;
  c.fields = {
      {"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1}, {"velocity", 12, kFloat32, 1}};
  c.width = 0xffffffffu;
  c.height = 0xffffffffu;
  c.point_step = 16;
  c.row_step = 0xffffffffu;
  EXPECT_THAT(errorOf(c), HasSubstr("does not match"));
  c.point_step = 0;
  c.row_step = 0;
  EXPECT_THAT(errorOf(c), HasSubstr("exceeds point_step 0"));
}

// Random field tables and bytes: the decoder returns points or throws std::runtime_error,
// never anything else (ASan/UBSan builds check the memory side).
TEST(PointCloudDecode, RandomInputsReturnOrThrow) {
  std::mt19937 rng(20240611);
  const std::vector<std::string> names{"x",         "y",   "z",     "velocity", "doppler", "v_doppler_mps",
                                       "intensity", "snr", "power", "rgb",      ""};
  auto uniform = [&](std::uint32_t lo, std::uint32_t hi) {
    return std::uniform_int_distribution<std::uint32_t>(lo, hi)(rng);
  };
  int decoded = 0, rejected = 0;
  std::size_t points = 0;
  for (int iter = 0; iter < 5000; ++iter) {
    CloudBuffer c;
    const bool plausible = iter % 2 == 0;  // half the cases start from a valid layout
    c.point_step = plausible ? uniform(16, 48) : uniform(0, 64);
    const std::uint32_t n_fields = plausible ? uniform(4, 7) : uniform(0, 8);
    for (std::uint32_t f = 0; f < n_fields; ++f) {
      CloudField field;
      field.name =
          plausible && f < 4 ? names[f] : names[uniform(0, static_cast<std::uint32_t>(names.size() - 1))];
      field.datatype = static_cast<std::uint8_t>(plausible ? uniform(1, 8) : uniform(0, 12));
      field.offset = plausible ? uniform(0, c.point_step > 8 ? c.point_step - 8 : 0) : uniform(0, 80);
      field.count = uniform(0, 100) < 90 ? 1 : uniform(0, 4);
      if (uniform(0, 1000) == 0) field.offset = 0xffffffffu;
      if (uniform(0, 1000) == 0) field.count = 0xffffffffu;
      c.fields.push_back(field);
    }
    c.width = uniform(0, 20);
    c.height = uniform(0, 100) < 80 ? 1 : uniform(0, 3);
    c.row_step = uniform(0, 100) < 80 ? c.width * c.point_step + (uniform(0, 3) == 0 ? uniform(0, 8) : 0)
                                      : uniform(0, 1000);
    if (uniform(0, 200) == 0) c.width = 0xffffffffu;
    c.is_bigendian = uniform(0, 1) == 1;
    std::size_t size = static_cast<std::size_t>(c.row_step) * c.height;
    if (uniform(0, 100) < 20) size = uniform(0, 2000);
    std::vector<std::uint8_t> data(size);
    for (auto& b : data) b = static_cast<std::uint8_t>(uniform(0, 255));
    c.data = data.data();
    c.size = data.size();
    try {
      const DecodedCloud out = decodePointCloud(c, {}, "w", "t");
      ++decoded;
      points += out.points.size();
      for (const RadarPoint& p : out.points) {
        ASSERT_TRUE(p.p_r.allFinite() && std::isfinite(p.doppler) && std::isfinite(p.intensity));
      }
      ASSERT_LE(out.points.size() + static_cast<std::size_t>(out.nonfinite),
                static_cast<std::size_t>(c.width) * c.height);
    } catch (const std::runtime_error&) {
      ++rejected;
    }
  }
  // Both outcomes must actually be exercised.
  EXPECT_GT(decoded, 500);
  EXPECT_GT(rejected, 500);
  EXPECT_GT(points, 1000u);
}

}  // namespace
}  // namespace mrio::detail
