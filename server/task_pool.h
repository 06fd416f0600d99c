// A few threads that run posted tasks in order (mesh decoding off the gRPC callback threads,
// which must not block).  Bounded: at most `max_tasks` tasks and `max_bytes` of their
// declared weight (a Predict's request size) wait or run at once; try_post refuses beyond,
// so a burst of large meshes cannot pile up in memory ahead of the decoders.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace autorig::server {

class TaskPool {
 public:
  explicit TaskPool(int threads, std::int64_t max_tasks = std::numeric_limits<std::int64_t>::max(),
                    std::int64_t max_bytes = std::numeric_limits<std::int64_t>::max());
  ~TaskPool();  // runs the tasks already posted, then joins
  TaskPool(const TaskPool&) = delete;
  TaskPool& operator=(const TaskPool&) = delete;

  // Queues `task` unless max_tasks tasks or max_bytes bytes are already waiting or running
  // (a single task heavier than max_bytes is taken when the pool is idle); false if refused.
  bool try_post(std::function<void()> task, std::int64_t bytes = 0);
  void stop();

  // Tasks and bytes waiting or running.
  std::pair<std::int64_t, std::int64_t> load() const;

 private:
  struct Task {
    std::function<void()> run;
    std::int64_t bytes = 0;
  };
  mutable std::mutex mu_;
  std::condition_variable ready_;
  std::deque<Task> tasks_;
  std::int64_t max_tasks_, max_bytes_;
  std::int64_t tasks_in_ = 0, bytes_in_ = 0;  // waiting or running
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace autorig::server
