#include "server/change_feed.h"

namespace autorig::server {

ChangeFeed::ChangeFeed(Handler handler) : handler_(std::move(handler)), thread_([this] { run(); }) {}

ChangeFeed::~ChangeFeed() { stop(); }

void ChangeFeed::post(const std::string& job_id) {
  std::lock_guard lock(mu_);
  if (stopping_ || !pending_.insert(job_id).second) return;
  order_.push_back(job_id);
  changed_.notify_all();
}

void ChangeFeed::flush() {
  std::unique_lock lock(mu_);
  changed_.wait(lock, [this] { return (order_.empty() && !handling_) || stopped_; });
}

void ChangeFeed::stop() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void ChangeFeed::run() {
  std::unique_lock lock(mu_);
  for (;;) {  // ends when stopping with nothing pending
    changed_.wait(lock, [this] { return stopping_ || !order_.empty(); });
    if (order_.empty()) {  // stopping, nothing pending
      stopped_ = true;
      changed_.notify_all();
      return;
    }
    std::string job_id = std::move(order_.front());
    order_.pop_front();
    pending_.erase(job_id);  // a post from here on is a new change, handled again
    handling_ = true;
    lock.unlock();
    handler_(job_id);
    lock.lock();
    handling_ = false;
    changed_.notify_all();
  }
}

}  // namespace autorig::server
