#include "server/task_pool.h"

namespace autorig::server {

TaskPool::TaskPool(int threads, std::int64_t max_tasks, std::int64_t max_bytes)
    : max_tasks_(max_tasks), max_bytes_(max_bytes) {
  for (int i = 0; i < threads; ++i)
    threads_.emplace_back([this] {
      for (;;) {
        Task task;
        {
          std::unique_lock lock(mu_);
          ready_.wait(lock, [&] { return stopping_ || !tasks_.empty(); });
          if (tasks_.empty()) return;
          task = std::move(tasks_.front());
          tasks_.pop_front();
        }
        task.run();
        std::lock_guard lock(mu_);
        --tasks_in_;
        bytes_in_ -= task.bytes;
      }
    });
}

TaskPool::~TaskPool() { stop(); }

bool TaskPool::try_post(std::function<void()> task, std::int64_t bytes) {
  {
    std::lock_guard lock(mu_);
    if (tasks_in_ >= max_tasks_) return false;
    if (tasks_in_ > 0 && bytes_in_ + bytes > max_bytes_) return false;
    ++tasks_in_;
    bytes_in_ += bytes;
    tasks_.push_back(Task{std::move(task), bytes});
  }
  ready_.notify_one();
  return true;
}

std::pair<std::int64_t, std::int64_t> TaskPool::load() const {
  std::lock_guard lock(mu_);
  return {tasks_in_, bytes_in_};
}

void TaskPool::stop() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  ready_.notify_all();
  for (auto& t : threads_)
    if (t.joinable()) t.join();
  threads_.clear();
}

}  // namespace autorig::server
