#include "mrio/core/time.h"

#include <cinttypes>
#include <cstdio>
#include <cstdlib>

namespace mrio {

std::string formatTime(Timestamp t) {
  const bool negative = t < 0;
  const std::uint64_t a = negative ? static_cast<std::uint64_t>(-(t + 1)) + 1 : static_cast<std::uint64_t>(t);
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%s%" PRIu64 ".%09" PRIu64, negative ? "-" : "",
                static_cast<std::uint64_t>(a / 1000000000ULL), static_cast<std::uint64_t>(a % 1000000000ULL));
  return buf;
}

}  // namespace mrio
