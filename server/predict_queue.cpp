#include "server/predict_queue.h"

#include <absl/strings/str_cat.h>

#include <algorithm>

namespace autorig::server {

PredictQueue::PredictQueue(std::size_t capacity, std::size_t max_batch_size, Duration batch_delay)
    : capacity_(capacity), max_batch_size_(std::max<std::size_t>(1, max_batch_size)), batch_delay_(batch_delay) {}

absl::Status PredictQueue::push(PendingPtr p) {
  if (items_.size() >= capacity_)
    return absl::ResourceExhaustedError(
        absl::StrCat("predict queue is full (", capacity_, " requests waiting, queue_depth); retry later"));
  items_.push_back(std::move(p));
  return absl::OkStatus();
}

void PredictQueue::push_front(std::vector<PendingPtr> items) {
  items_.insert(items_.begin(), std::make_move_iterator(items.begin()), std::make_move_iterator(items.end()));
}

std::vector<PendingPtr> PredictQueue::expire(TimePoint now) {
  std::vector<PendingPtr> expired;
  std::deque<PendingPtr> kept;
  for (PendingPtr& p : items_) {
    if (p->done()) continue;
    if (p->deadline <= now)
      expired.push_back(std::move(p));
    else
      kept.push_back(std::move(p));
  }
  items_.swap(kept);
  return expired;
}

bool PredictQueue::ready(TimePoint now) const {
  if (items_.empty()) return false;
  return items_.size() >= max_batch_size_ || now - items_.front()->enqueued >= batch_delay_;
}

std::size_t PredictQueue::batch_bytes(const autorig::v1::PredictItem& item) {
  // A returned scene GLB holds the file decoded (meshopt, morph targets): an original VALID
  // avatar of 2.2 MB comes back as 21 MB.  Counting the file at kSceneGrowth times its size
  // keeps a batch's CompletePredict (and so the answer) under the message limit.
  return item.ByteSizeLong() + kSceneGrowth * item.source_file().data().size();
}

std::vector<PendingPtr> PredictQueue::take_batch(std::size_t max_bytes) {
  std::vector<PendingPtr> batch;
  std::size_t bytes = 0;
  while (!items_.empty() && batch.size() < max_batch_size_) {
    if (items_.front()->done()) {
      items_.pop_front();
      continue;
    }
    const std::size_t item_bytes = batch_bytes(items_.front()->item);
    if (!batch.empty() && bytes + item_bytes > max_bytes) break;
    bytes += item_bytes;
    batch.push_back(std::move(items_.front()));
    items_.pop_front();
  }
  return batch;
}

std::optional<TimePoint> PredictQueue::next_event() const {
  if (items_.empty()) return std::nullopt;
  TimePoint next = items_.front()->enqueued + batch_delay_;
  for (const PendingPtr& p : items_) next = std::min(next, p->deadline);
  return next;
}

}  // namespace autorig::server
