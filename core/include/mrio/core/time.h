#pragma once
#include <cmath>
#include <cstdint>
#include <string>

namespace mrio {

/// Nanoseconds since an arbitrary epoch (ROS stamps: since the Unix epoch).
using Timestamp = std::int64_t;

inline double toSeconds(Timestamp t) { return static_cast<double>(t) * 1e-9; }
inline Timestamp fromSeconds(double s) { return static_cast<Timestamp>(std::llround(s * 1e9)); }
inline Timestamp fromSecNsec(std::int64_t sec, std::int64_t nsec) { return sec * 1'000'000'000LL + nsec; }
/// "1234.567890123" with nanosecond precision, for messages and TUM files.
std::string formatTime(Timestamp t);

}  // namespace mrio
