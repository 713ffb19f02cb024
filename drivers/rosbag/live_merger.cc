#include "mrio/drivers/live_merger.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace mrio {

namespace {
constexpr Timestamp kNever = std::numeric_limits<Timestamp>::min();
}

LiveMerger::LiveMerger(int streams, double max_delay_s, double max_lead_s)
    : newest_(static_cast<std::size_t>(std::max(streams, 0)), kNever),
      newest_any_(kNever),
      released_(kNever),
      max_delay_(fromSeconds(std::isfinite(max_delay_s) ? max_delay_s : -1.0)),
      max_lead_(fromSeconds(std::isfinite(max_lead_s) ? max_lead_s : -1.0)) {
  if (streams <= 0) throw std::invalid_argument("LiveMerger needs at least one stream");
  if (!(max_delay_s >= 0.0) || !std::isfinite(max_delay_s))
    throw std::invalid_argument("LiveMerger max_delay_s must be finite and >= 0");
  if (!(max_lead_s > max_delay_s) || !std::isfinite(max_lead_s))
    throw std::invalid_argument("LiveMerger max_lead_s must be finite and > max_delay_s");
}

bool LiveMerger::push(int stream, BagMessage message) {
  if (stream < 0 || static_cast<std::size_t>(stream) >= newest_.size())
    throw std::out_of_range("LiveMerger: no stream " + std::to_string(stream));
  const Timestamp t = messageTime(message);
  if (t < released_) {
    ++dropped_;
    return false;
  }
  if (newest_any_ != kNever && t > newest_any_ + max_lead_) {
    ++ahead_;
    return false;
  }
  Timestamp& newest = newest_[static_cast<std::size_t>(stream)];
  newest = std::max(newest, t);
  newest_any_ = std::max(newest_any_, t);
  heap_.push_back(Entry{t, order_++, std::move(message)});
  std::push_heap(heap_.begin(), heap_.end(), Later{});
  return true;
}

bool LiveMerger::take(BagMessage* out) {
  std::pop_heap(heap_.begin(), heap_.end(), Later{});
  released_ = std::max(released_, heap_.back().t);
  *out = std::move(heap_.back().message);
  heap_.pop_back();
  return true;
}

bool LiveMerger::pop(BagMessage* out) {
  if (heap_.empty()) return false;
  const Timestamp t = heap_.front().t;
  const bool all_past =
      std::all_of(newest_.begin(), newest_.end(), [t](Timestamp n) { return n != kNever && n >= t; });
  if (!all_past && t > newest_any_ - max_delay_) return false;
  return take(out);
}

bool LiveMerger::drain(BagMessage* out) { return heap_.empty() ? false : take(out); }

}  // namespace mrio
