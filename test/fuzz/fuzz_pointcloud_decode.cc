// libFuzzer target: arbitrary bytes as a PointCloud2 field table, geometry and payload.
// The decoder must return points or throw std::runtime_error, never crash or read out of bounds.
#include <fuzzer/FuzzedDataProvider.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "pointcloud_decode.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  FuzzedDataProvider in(bytes, size);
  static const char* const kNames[] = {"x",         "y",   "z",     "velocity", "doppler", "v_doppler_mps",
                                       "intensity", "snr", "power", "rgb"};
  mrio::detail::CloudBuffer cloud;
  const std::size_t n_fields = in.ConsumeIntegralInRange<std::size_t>(0, 12);
  for (std::size_t i = 0; i < n_fields; ++i) {
    mrio::detail::CloudField f;
    f.name = in.ConsumeBool() ? std::string(kNames[in.ConsumeIntegralInRange<std::size_t>(0, 9)])
                              : in.ConsumeRandomLengthString(8);
    f.offset = in.ConsumeBool() ? in.ConsumeIntegralInRange<std::uint32_t>(0, 64)
                                : in.ConsumeIntegral<std::uint32_t>();
    f.datatype = in.ConsumeIntegral<std::uint8_t>();
    f.count = in.ConsumeBool() ? 1 : in.ConsumeIntegral<std::uint32_t>();
    cloud.fields.push_back(f);
  }
  const bool small = in.ConsumeBool();  // mostly plausible sizes, sometimes anything
  cloud.width = small ? in.ConsumeIntegralInRange<std::uint32_t>(0, 64) : in.ConsumeIntegral<std::uint32_t>();
  cloud.height = small ? in.ConsumeIntegralInRange<std::uint32_t>(0, 4) : in.ConsumeIntegral<std::uint32_t>();
  cloud.point_step =
      small ? in.ConsumeIntegralInRange<std::uint32_t>(0, 64) : in.ConsumeIntegral<std::uint32_t>();
  cloud.row_step = in.ConsumeBool() ? cloud.width * cloud.point_step : in.ConsumeIntegral<std::uint32_t>();
  cloud.is_bigendian = in.ConsumeBool();
  mrio::detail::CloudFieldNames names;
  if (in.ConsumeBool()) names.doppler = in.ConsumeRandomLengthString(16);
  if (in.ConsumeBool()) names.intensity = in.ConsumeRandomLengthString(16);
  // The payload is a separate heap copy so ASan catches any read past its end.
  const std::vector<std::uint8_t> data = in.ConsumeRemainingBytes<std::uint8_t>();
  cloud.data = data.data();
  cloud.size = data.size();
  try {
    const mrio::detail::DecodedCloud out = mrio::detail::decodePointCloud(cloud, names, "fuzz", "t=0");
    if (out.points.size() > static_cast<std::uint64_t>(cloud.width) * cloud.height) __builtin_trap();
  } catch (const std::runtime_error&) {
  }
  return 0;
}
