#include "server/stream_timer.h"

#include <algorithm>

namespace autorig::server {

StreamTimer::StreamTimer() : thread_([this] { run(); }) {}

StreamTimer::~StreamTimer() { stop(); }

StreamTimer::Id StreamTimer::add(Duration timeout, std::function<void()> expire) {
  std::lock_guard lock(mu_);
  const Id id = next_id_++;
  entries_.emplace(id, Entry{std::chrono::steady_clock::now() + timeout, timeout, std::move(expire)});
  changed_.notify_all();
  return id;
}

void StreamTimer::touch(Id id) {
  std::lock_guard lock(mu_);
  // A later deadline needs no wake-up: the thread re-reads deadlines when it wakes.
  if (auto it = entries_.find(id); it != entries_.end())
    it->second.deadline = std::chrono::steady_clock::now() + it->second.timeout;
}

void StreamTimer::remove(Id id) {
  if (id == 0) return;  // never added
  std::unique_lock lock(mu_);
  entries_.erase(id);
  if (std::this_thread::get_id() == thread_.get_id()) return;
  changed_.wait(lock, [&] { return firing_ != id; });
}

std::size_t StreamTimer::size() const {
  std::lock_guard lock(mu_);
  return entries_.size();
}

void StreamTimer::stop() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void StreamTimer::run() {
  std::unique_lock lock(mu_);
  while (!stopping_) {
    const auto now = std::chrono::steady_clock::now();
    auto due = entries_.end();
    auto next = std::chrono::steady_clock::time_point::max();
    for (auto it = entries_.begin(); it != entries_.end(); ++it) {
      if (it->second.deadline <= now) {
        due = it;
        break;
      }
      next = std::min(next, it->second.deadline);
    }
    if (due != entries_.end()) {
      firing_ = due->first;
      std::function<void()> expire = std::move(due->second.expire);
      entries_.erase(due);
      lock.unlock();
      expire();
      lock.lock();
      firing_ = 0;
      changed_.notify_all();
      continue;
    }
    if (next == std::chrono::steady_clock::time_point::max())
      changed_.wait(lock);
    else
      changed_.wait_until(lock, next);
  }
}

}  // namespace autorig::server
