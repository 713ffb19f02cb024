#pragma once
// Live input in measurement-time order, without ROS types. Each stream (one topic) delivers its
// messages in order but the streams interleave with their own transport delays. A message is
// released once every stream has delivered something at least as late, or once it is max_delay
// older than the newest message of any stream: a silent stream (a radar that publishes nothing
// while its clutter removal sees nothing, a dead sensor) must not stall the others.
#include <cstdint>
#include <vector>

#include "mrio/drivers/bag_reader.h"

namespace mrio {

class LiveMerger {
 public:
  /// max_lead_s: a message this far ahead of everything seen so far is a clock glitch, not data:
  /// taken, it would release every queued message at once and make all later ones late.
  LiveMerger(int streams, double max_delay_s, double max_lead_s = 10.0);
  /// Queues a message of `stream`; false (and counted) when it is older than a message already
  /// released, which the estimators could not take any more (dropped()), or a clock jump ahead of
  /// all streams by more than max_lead_s (ahead()).
  bool push(int stream, BagMessage message);
  /// The next message that may be released; false when none may yet.
  bool pop(BagMessage* out);
  /// The next message whatever the streams say (end of input); false when empty.
  bool drain(BagMessage* out);
  std::int64_t dropped() const { return dropped_; }
  std::int64_t ahead() const { return ahead_; }
  std::size_t queued() const { return heap_.size(); }

 private:
  struct Entry {
    Timestamp t;
    std::uint64_t order;  ///< arrival order: ties keep it
    BagMessage message;
  };
  struct Later {
    bool operator()(const Entry& a, const Entry& b) const {
      return a.t != b.t ? a.t > b.t : a.order > b.order;
    }
  };
  bool take(BagMessage* out);
  std::vector<Entry> heap_;        ///< std::push_heap / pop_heap with Later: the earliest on top
  std::vector<Timestamp> newest_;  ///< per stream, kNever until it delivered
  Timestamp newest_any_;
  Timestamp released_;
  Timestamp max_delay_;
  Timestamp max_lead_;
  std::uint64_t order_ = 0;
  std::int64_t dropped_ = 0;
  std::int64_t ahead_ = 0;
};

}  // namespace mrio
