// Fuzz target: arbitrary bytes as a PointCloud2 field table, geometry and payload.
// The decoder must return points or throw std::runtime_error, never crash or read out of bounds.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_input.h"
#include "pointcloud_decode.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  mrio::fuzz::FuzzInput in(bytes, size);
  static const char* const kNames[] = {"x",         "y",   "z",     "velocity", "doppler", "v_doppler_mps",
                                       "intensity", "snr", "power", "rgb"};
  mrio::detail::CloudBuffer cloud;
  const std::size_t n_fields = in.integralInRange<std::size_t>(0, 12);
  for (std::size_t i = 0; i < n_fields; ++i) {
    mrio::detail::CloudField f;
    f.name = in.boolean() ? std::string(kNames[in.integralInRange<std::size_t>(0, 9)]) : in.string(8);
    f.offset = in.boolean() ? in.integralInRange<std::uint32_t>(0, 64) : in.integral<std::uint32_t>();
    f.datatype = in.integral<std::uint8_t>();
    f.count = in.boolean() ? 1 : in.integral<std::uint32_t>();
    cloud.fields.push_back(f);
  }
  const bool small = in.boolean();  // mostly plausible sizes, sometimes anything
  cloud.width = small ? in.integralInRange<std::uint32_t>(0, 64) : in.integral<std::uint32_t>();
  cloud.height = small ? in.integralInRange<std::uint32_t>(0, 4) : in.integral<std::uint32_t>();
  cloud.point_step = small ? in.integralInRange<std::uint32_t>(0, 64) : in.integral<std::uint32_t>();
  cloud.row_step = in.boolean() ? cloud.width * cloud.point_step : in.integral<std::uint32_t>();
  cloud.is_bigendian = in.boolean();
  mrio::detail::CloudFieldNames names;
  if (in.boolean()) names.doppler = in.string(16);
  if (in.boolean()) names.intensity = in.string(16);
  // The payload is a separate heap copy so ASan catches any read past its end.
  const std::vector<std::uint8_t> data = in.remainingBytes();
  cloud.data = data.data();
  cloud.size = data.size();
  try {
    const mrio::detail::DecodedCloud out = mrio::detail::decodePointCloud(cloud, names, "fuzz", "t=0");
    if (out.points.size() > static_cast<std::uint64_t>(cloud.width) * cloud.height) __builtin_trap();
  } catch (const std::runtime_error&) {
  }
  return 0;
}
