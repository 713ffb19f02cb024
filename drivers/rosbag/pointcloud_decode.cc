#include "pointcloud_decode.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace mrio::detail {

bool hostIsBigEndian() {
  const std::uint16_t probe = 1;
  std::uint8_t first = 0;
  std::memcpy(&first, &probe, 1);
  return first == 0;
}

namespace {

template <typename T>
T load(const std::uint8_t* p, bool swap) {
  std::uint8_t bytes[sizeof(T)];
  std::memcpy(bytes, p, sizeof(T));
  if (swap) {
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
  }
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  return value;
}

double loadAs(std::uint8_t datatype, const std::uint8_t* p, bool swap) {
  switch (datatype) {
    case kInt8:
      return load<std::int8_t>(p, false);
    case kUint8:
      return load<std::uint8_t>(p, false);
    case kInt16:
      return load<std::int16_t>(p, swap);
    case kUint16:
      return load<std::uint16_t>(p, swap);
    case kInt32:
      return load<std::int32_t>(p, swap);
    case kUint32:
      return load<std::uint32_t>(p, swap);
    case kFloat32:
      return load<float>(p, swap);
    case kFloat64:
      return load<double>(p, swap);
    default:
      return 0.0;  // unreachable: datatypes are validated before decoding
  }
}

const CloudField* findField(const std::vector<CloudField>& fields, const std::string& name) {
  for (const CloudField& f : fields) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

const CloudField* findFirst(const std::vector<CloudField>& fields, const std::vector<std::string>& names) {
  for (const std::string& n : names) {
    if (const CloudField* f = findField(fields, n)) return f;
  }
  return nullptr;
}

std::string joinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

}  // namespace

std::size_t pointFieldSize(std::uint8_t datatype) {
  switch (datatype) {
    case kInt8:
    case kUint8:
      return 1;
    case kInt16:
    case kUint16:
      return 2;
    case kInt32:
    case kUint32:
    case kFloat32:
      return 4;
    case kFloat64:
      return 8;
    default:
      return 0;
  }
}

std::string pointFieldTypeName(std::uint8_t datatype) {
  switch (datatype) {
    case kInt8:
      return "INT8";
    case kUint8:
      return "UINT8";
    case kInt16:
      return "INT16";
    case kUint16:
      return "UINT16";
    case kInt32:
      return "INT32";
    case kUint32:
      return "UINT32";
    case kFloat32:
      return "FLOAT32";
    case kFloat64:
      return "FLOAT64";
    default:
      return fmt::format("datatype {}", static_cast<int>(datatype));
  }
}

std::string describeFields(const std::vector<CloudField>& fields) {
  if (fields.empty()) return "none";
  std::string out;
  for (const CloudField& f : fields) out += (out.empty() ? "" : ", ") + f.name;
  return out;
}

const std::vector<std::string>& defaultDopplerFields() {
  static const std::vector<std::string> names{"velocity", "doppler", "v_doppler_mps"};
  return names;
}

const std::vector<std::string>& defaultIntensityFields() {
  static const std::vector<std::string> names{"intensity", "snr", "power"};
  return names;
}

const CloudField* findDopplerField(const std::vector<CloudField>& fields, const std::string& configured) {
  return configured.empty() ? findFirst(fields, defaultDopplerFields()) : findField(fields, configured);
}

DecodedCloud decodePointCloud(const CloudBuffer& cloud, const CloudFieldNames& names,
                              const std::string& where, const std::string& when) {
  auto fail = [&](const std::string& problem) {
    return std::runtime_error(fmt::format("{}: {} at {}", where, problem, when));
  };
  DecodedCloud out;
  // 64-bit products: uint32 * uint32 cannot overflow them.
  const std::uint64_t n_points = static_cast<std::uint64_t>(cloud.width) * cloud.height;
  const std::uint64_t expected = static_cast<std::uint64_t>(cloud.row_step) * cloud.height;
  if (cloud.size != expected) {
    throw fail(fmt::format("data size {} does not match row_step {} * height {} = {}", cloud.size,
                           cloud.row_step, cloud.height, expected));
  }
  const CloudField* fi = names.intensity.empty() ? findFirst(cloud.fields, defaultIntensityFields())
                                                 : findField(cloud.fields, names.intensity);
  out.has_intensity = fi != nullptr;
  // Drivers publish empty scans with no fields at all: nothing to validate.
  if (n_points == 0) return out;
  // A field the config names must be there: without it its intensity gate would silently be off.
  if (!fi && !names.intensity.empty())
    throw fail(fmt::format("no intensity field '{}' (the config's intensity_field); fields present: {}",
                           names.intensity, describeFields(cloud.fields)));
  const std::uint64_t row_bytes = static_cast<std::uint64_t>(cloud.width) * cloud.point_step;
  if (cloud.row_step < row_bytes) {
    throw fail(fmt::format("row_step {} is smaller than width {} * point_step {}", cloud.row_step,
                           cloud.width, cloud.point_step));
  }
  // Unknown datatypes are only an error on the fields we decode (checked below).
  for (const CloudField& f : cloud.fields) {
    const std::size_t size = pointFieldSize(f.datatype);
    if (size == 0) continue;
    const std::uint64_t end =
        static_cast<std::uint64_t>(f.offset) + size * std::max<std::uint64_t>(f.count, 1);
    if (end > cloud.point_step) {
      throw fail(fmt::format("field '{}' at offset {} ({}{}) exceeds point_step {}", f.name, f.offset,
                             pointFieldTypeName(f.datatype), f.count > 1 ? fmt::format(" x{}", f.count) : "",
                             cloud.point_step));
    }
  }
  auto require = [&](const CloudField* f, const std::string& what) {
    if (f == nullptr)
      throw fail(fmt::format("missing {} (fields present: {})", what, describeFields(cloud.fields)));
    if (pointFieldSize(f->datatype) == 0) {
      throw fail(fmt::format("field '{}' has unsupported {}", f->name, pointFieldTypeName(f->datatype)));
    }
    return f;
  };
  const CloudField* fx = require(findField(cloud.fields, "x"), "field 'x'");
  const CloudField* fy = require(findField(cloud.fields, "y"), "field 'y'");
  const CloudField* fz = require(findField(cloud.fields, "z"), "field 'z'");
  const CloudField* fd = require(
      findDopplerField(cloud.fields, names.doppler),
      names.doppler.empty() ? fmt::format("Doppler field (one of {})", joinNames(defaultDopplerFields()))
                            : fmt::format("Doppler field '{}'", names.doppler));
  if (fi != nullptr) require(fi, "intensity field");

  const bool swap = cloud.is_bigendian != hostIsBigEndian();
  // The size check above bounds n_points by the data size (point_step >= 4 with x present).
  out.points.reserve(static_cast<std::size_t>(n_points));
  for (std::uint32_t row = 0; row < cloud.height; ++row) {
    const std::uint8_t* row_ptr = cloud.data + static_cast<std::size_t>(row) * cloud.row_step;
    for (std::uint32_t col = 0; col < cloud.width; ++col) {
      const std::uint8_t* p = row_ptr + static_cast<std::size_t>(col) * cloud.point_step;
      RadarPoint pt;
      pt.p_r = {loadAs(fx->datatype, p + fx->offset, swap), loadAs(fy->datatype, p + fy->offset, swap),
                loadAs(fz->datatype, p + fz->offset, swap)};
      pt.doppler = loadAs(fd->datatype, p + fd->offset, swap);
      pt.intensity = fi ? loadAs(fi->datatype, p + fi->offset, swap) : 0.0;
      if (!pt.p_r.allFinite() || !std::isfinite(pt.doppler) || !std::isfinite(pt.intensity)) {
        ++out.nonfinite;
        continue;
      }
      out.points.push_back(pt);
    }
  }
  return out;
}

}  // namespace mrio::detail
