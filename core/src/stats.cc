#include "mrio/core/stats.h"

#include <algorithm>

namespace mrio {

void RunStats::merge(const RunStats& o, const std::string& prefix) {
  for (const auto& [k, v] : o.counters_) counters_[prefix + k] += v;
  for (const auto& [k, v] : o.timings_) {
    StageTiming& s = timings_[prefix + k];
    s.total_s += v.total_s;
    s.max_s = std::max(s.max_s, v.max_s);
    s.calls += v.calls;
  }
}

}  // namespace mrio
