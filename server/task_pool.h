// A few threads that run posted tasks in order (mesh decoding off the gRPC callback threads,
// which must not block).
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace autorig::server {

class TaskPool {
 public:
  explicit TaskPool(int threads);
  ~TaskPool();  // runs the tasks already posted, then joins
  TaskPool(const TaskPool&) = delete;
  TaskPool& operator=(const TaskPool&) = delete;

  void post(std::function<void()> task);
  void stop();

 private:
  std::mutex mu_;
  std::condition_variable ready_;
  std::deque<std::function<void()>> tasks_;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace autorig::server
