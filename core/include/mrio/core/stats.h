#pragma once
// Run statistics owned by each estimator or driver (no globals): named counters and
// per-stage wall-clock timings, reported in every run summary.
#include <chrono>
#include <cstdint>
#include <map>
#include <string>

namespace mrio {

struct StageTiming {
  double total_s = 0.0;
  double max_s = 0.0;
  std::int64_t calls = 0;
  double meanUs() const { return calls ? 1e6 * total_s / static_cast<double>(calls) : 0.0; }
};

class RunStats {
 public:
  void count(const std::string& key, std::int64_t n = 1) { counters_[key] += n; }
  void addTiming(const std::string& stage, double seconds) {
    StageTiming& s = timings_[stage];
    s.total_s += seconds;
    s.max_s = seconds > s.max_s ? seconds : s.max_s;
    ++s.calls;
  }
  void merge(const RunStats& o, const std::string& prefix = "");
  const std::map<std::string, std::int64_t>& counters() const { return counters_; }
  const std::map<std::string, StageTiming>& timings() const { return timings_; }
  std::int64_t counter(const std::string& key) const {
    auto it = counters_.find(key);
    return it == counters_.end() ? 0 : it->second;
  }

 private:
  std::map<std::string, std::int64_t> counters_;
  std::map<std::string, StageTiming> timings_;
};

/// Adds the scope's wall time to `stats` under `stage`.
class ScopedTimer {
 public:
  ScopedTimer(RunStats& stats, const char* stage)
      : stats_(stats), stage_(stage), start_(std::chrono::steady_clock::now()) {}
  ~ScopedTimer() {
    stats_.addTiming(stage_,
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
  }
  ScopedTimer(const ScopedTimer&) = delete;
  ScopedTimer& operator=(const ScopedTimer&) = delete;

 private:
  RunStats& stats_;
  const char* stage_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace mrio
