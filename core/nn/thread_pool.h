// The engine's one thread pool: fork-join over a fixed set of threads (the caller plus
// threads − 1 workers).  A process creates it with (cores / MPI ranks) threads and hands
// it to its models (ParamStore::set_pool); core/ never creates one by itself.  Without a
// pool everything runs on the calling thread.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <type_traits>
#include <vector>

namespace autorig::nn {

class ThreadPool {
 public:
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int threads() const { return threads_; }

  // Calls fn(task) for task in [0, tasks) and returns when all are done; thread t runs
  // tasks t, t + threads, …  A call from inside a task runs inline (no nesting).
  template <class Fn>
  void run(int tasks, Fn&& fn) {
    if (tasks <= 0) return;
    if (tasks == 1 || threads_ == 1 || inside_task()) {
      for (int t = 0; t < tasks; ++t) fn(t);
      return;
    }
    // Fn may be deduced as an (const) lvalue reference: the trampoline takes the object type.
    using F = std::remove_reference_t<Fn>;
    dispatch(tasks, &invoke<F>, const_cast<void*>(static_cast<const void*>(std::addressof(fn))));
  }

  static bool inside_task();

 private:
  using Trampoline = void (*)(void*, int);
  template <class Fn>
  static void invoke(void* fn, int task) {
    (*static_cast<Fn*>(fn))(task);
  }
  void dispatch(int tasks, Trampoline trampoline, void* fn);
  void worker(int index);
  void run_share(int index);

  int threads_;
  std::vector<std::thread> workers_;
  // The current job, published by bumping generation_.
  Trampoline trampoline_ = nullptr;
  void* fn_ = nullptr;
  int tasks_ = 0;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> pending_{0};
  std::atomic<bool> stop_{false};
};

// fn(begin, end) over contiguous parts of [0, n), one per thread of the pool; a single
// fn(0, n) on the calling thread without a pool, inside a task, or when n · cost (in
// elements touched) is too small to pay for a fork.  For work whose result does not depend
// on where [0, n) is cut (elementwise passes).
template <class Fn>
void for_ranges(ThreadPool* pool, std::int64_t n, std::int64_t cost, Fn&& fn) {
  constexpr std::int64_t kMinWork = 1 << 16;
  const int threads = pool == nullptr || ThreadPool::inside_task() || n * cost < kMinWork
                          ? 1
                          : static_cast<int>(std::min<std::int64_t>(pool->threads(), n));
  if (threads <= 1) {
    if (n > 0) fn(std::int64_t{0}, n);
    return;
  }
  pool->run(threads, [&](int t) { fn(n * t / threads, n * (t + 1) / threads); });
}

}  // namespace autorig::nn
