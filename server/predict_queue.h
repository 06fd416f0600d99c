// The dynamic batcher's state, without threads: requests wait in arrival order; a batch is
// ready when max_batch_size requests wait or the oldest has waited batch_delay; a request
// whose deadline passes while it waits is taken out (the caller answers DEADLINE_EXCEEDED)
// and never computed.  Time comes in as arguments, so tests are exact.  Not thread-safe:
// WorkDispatcher holds the lock.
#pragma once

#include "server/clock.h"
#include "server/pending_predict.h"

#include <absl/status/status.h>

#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <vector>

namespace autorig::server {

using PendingPtr = std::shared_ptr<PendingPredict>;

class PredictQueue {
 public:
  PredictQueue(std::size_t capacity, std::size_t max_batch_size, Duration batch_delay);

  // ResourceExhausted when `capacity` requests already wait.  Uses p->enqueued and p->deadline.
  absl::Status push(PendingPtr p);
  // Back to the front (a lost worker's batch), ahead of newer requests; may exceed capacity.
  void push_front(std::vector<PendingPtr> items);

  // Removes and returns requests whose deadline is at or before `now`; answered
  // (cancelled) ones are dropped silently.
  std::vector<PendingPtr> expire(TimePoint now);
  bool ready(TimePoint now) const;
  // Up to max_batch_size requests, oldest first (expire() first to drop stale ones), and
  // after the first only while their batch_bytes add up to at most max_bytes.
  std::vector<PendingPtr> take_batch(std::size_t max_bytes = SIZE_MAX);
  // What an item weighs in a batch: its encoded size, a source_file counted kSceneGrowth
  // times over (the scene GLB it comes back as is that much larger).
  static constexpr std::size_t kSceneGrowth = 16;
  static std::size_t batch_bytes(const autorig::v1::PredictItem& item);
  // When ready() or expire() next changes without a push: the oldest's batch time or
  // the earliest deadline; nullopt when empty.
  std::optional<TimePoint> next_event() const;

  std::size_t size() const { return items_.size(); }
  bool empty() const { return items_.empty(); }
  std::size_t max_batch_size() const { return max_batch_size_; }

 private:
  std::size_t capacity_, max_batch_size_;
  Duration batch_delay_;
  std::deque<PendingPtr> items_;
};

}  // namespace autorig::server
