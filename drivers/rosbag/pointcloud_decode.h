#pragma once
// PointCloud2 decoding without ROS types, so it can be unit-tested and fuzzed on raw bytes.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "mrio/core/types.h"

namespace mrio::detail {

/// sensor_msgs/PointField datatype codes.
enum PointFieldType : std::uint8_t {
  kInt8 = 1,
  kUint8 = 2,
  kInt16 = 3,
  kUint16 = 4,
  kInt32 = 5,
  kUint32 = 6,
  kFloat32 = 7,
  kFloat64 = 8,
};

struct CloudField {
  std::string name;
  std::uint32_t offset = 0;
  std::uint8_t datatype = 0;
  std::uint32_t count = 1;
};

/// The layout and payload of one sensor_msgs/PointCloud2 (data is borrowed, not owned).
struct CloudBuffer {
  std::vector<CloudField> fields;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint32_t point_step = 0;
  std::uint32_t row_step = 0;
  bool is_bigendian = false;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
};

/// Field names to decode; empty means the first present of the default candidates.
struct CloudFieldNames {
  std::string doppler;    ///< default: velocity, doppler, v_doppler_mps (required)
  std::string intensity;  ///< default: intensity, snr, power (optional: 0 when absent)
};

struct DecodedCloud {
  std::vector<RadarPoint> points;
  std::int64_t nonfinite = 0;  ///< points dropped for a NaN/inf value
  bool has_intensity = false;  ///< the cloud has the intensity field (else intensities are 0)
};

/// 0 for unknown datatypes.
std::size_t pointFieldSize(std::uint8_t datatype);
/// "FLOAT32", or "datatype 9" for unknown codes.
std::string pointFieldTypeName(std::uint8_t datatype);
/// "x, y, z, intensity, velocity" for error messages and notes.
std::string describeFields(const std::vector<CloudField>& fields);
const std::vector<std::string>& defaultDopplerFields();
const std::vector<std::string>& defaultIntensityFields();
/// The Doppler field `configured` names (or the first default present), nullptr if none.
const CloudField* findDopplerField(const std::vector<CloudField>& fields, const std::string& configured);

/// Decodes x, y, z, Doppler and intensity of every point, dropping non-finite points.
/// Validates the data size against row_step * height, row_step against width * point_step, and
/// that every field of a known datatype fits inside point_step. Throws std::runtime_error as
/// "<where>: <problem> at <when>", e.g. "bag b: topic /r: field 'velocity' at offset 30
/// (FLOAT32) exceeds point_step 32 at t=12.000000000".
DecodedCloud decodePointCloud(const CloudBuffer& cloud, const CloudFieldNames& names,
                              const std::string& where, const std::string& when);

/// Byte order of this machine (PointCloud2 data is swapped when it differs from is_bigendian).
bool hostIsBigEndian();

}  // namespace mrio::detail
