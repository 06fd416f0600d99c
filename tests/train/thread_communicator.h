// An in-process Communicator for tests: N threads play N ranks, and the collectives are
// real, over shared memory.  Sums run in rank order on every rank, so all ranks get
// bit-identical results (as MPI's allreduce does for a fixed communicator).
#pragma once

#include "core/train/communicator.h"

#include <condition_variable>
#include <cstring>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace autorig::testing {

// The shared state of one group of thread ranks.
class ThreadHub {
 public:
  explicit ThreadHub(int size) : size_(size), slots_(static_cast<std::size_t>(size)), counts_(static_cast<std::size_t>(size)) {}
  int size() const { return size_; }

  // A reusable barrier (generation counting).
  void barrier() {
    std::unique_lock lock(mutex_);
    const auto gen = generation_;
    if (++waiting_ == size_) {
      waiting_ = 0;
      ++generation_;
      cv_.notify_all();
    } else {
      cv_.wait(lock, [&] { return generation_ != gen; });
    }
  }

  void post(int rank, void* p, std::size_t count) {
    slots_[static_cast<std::size_t>(rank)] = p;
    counts_[static_cast<std::size_t>(rank)] = count;
  }
  void* slot(int rank) const { return slots_[static_cast<std::size_t>(rank)]; }
  std::size_t count(int rank) const { return counts_[static_cast<std::size_t>(rank)]; }

 private:
  int size_;
  std::mutex mutex_;
  std::condition_variable cv_;
  int waiting_ = 0;
  std::uint64_t generation_ = 0;
  std::vector<void*> slots_;
  std::vector<std::size_t> counts_;
};

class ThreadCommunicator final : public train::Communicator {
 public:
  ThreadCommunicator(ThreadHub& hub, int rank) : hub_(hub), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return hub_.size(); }

  void allreduce_sum(std::span<float> d) override {
    ++float_allreduces_;
    reduce(d);
  }
  void allreduce_sum(std::span<double> d) override { reduce(d); }

  void broadcast(std::span<float> d, int root) override {
    hub_.post(rank_, d.data(), d.size());
    hub_.barrier();
    if (hub_.count(root) != d.size()) fail("broadcast: sizes differ between ranks");
    if (rank_ != root && !d.empty()) std::memcpy(d.data(), hub_.slot(root), d.size_bytes());
    hub_.barrier();
  }
  void broadcast(std::string& bytes, int root) override {
    hub_.post(rank_, &bytes, 0);
    hub_.barrier();
    if (rank_ != root) bytes = *static_cast<std::string*>(hub_.slot(root));
    hub_.barrier();
  }
  std::vector<std::string> gather(const std::string& bytes, int root) override {
    hub_.post(rank_, const_cast<std::string*>(&bytes), 0);
    hub_.barrier();
    std::vector<std::string> out;
    if (rank_ == root)
      for (int r = 0; r < size(); ++r) out.push_back(*static_cast<std::string*>(hub_.slot(r)));
    hub_.barrier();
    return out;
  }
  void barrier() override { hub_.barrier(); }

  std::int64_t allreduce_calls() const { return allreduce_calls_; }      // float and double
  std::int64_t float_allreduces() const { return float_allreduces_; }

 private:
  [[noreturn]] static void fail(const std::string& what) { throw std::logic_error("ThreadCommunicator: " + what); }

  template <class T>
  void reduce(std::span<T> d) {
    ++allreduce_calls_;
    hub_.post(rank_, d.data(), d.size());
    hub_.barrier();
    for (int r = 0; r < size(); ++r)
      if (hub_.count(r) != d.size()) fail("allreduce: sizes differ between ranks");
    scratch_.assign(d.size() * sizeof(T), 0);
    T* sum = reinterpret_cast<T*>(scratch_.data());
    for (int r = 0; r < size(); ++r) {
      const T* p = static_cast<const T*>(hub_.slot(r));
      for (std::size_t i = 0; i < d.size(); ++i) sum[i] = r == 0 ? p[i] : sum[i] + p[i];
    }
    hub_.barrier();  // everyone has read every rank's input
    if (!d.empty()) std::memcpy(d.data(), sum, d.size_bytes());
  }

  ThreadHub& hub_;
  int rank_;
  std::vector<unsigned char> scratch_;
  std::int64_t allreduce_calls_ = 0, float_allreduces_ = 0;
};

// Runs fn(comm) on `ranks` threads and joins them.
inline void run_ranks(int ranks, const std::function<void(ThreadCommunicator&)>& fn) {
  ThreadHub hub(ranks);
  std::vector<std::thread> threads;
  for (int r = 0; r < ranks; ++r)
    threads.emplace_back([&hub, &fn, r] {
      ThreadCommunicator comm(hub, r);
      fn(comm);
    });
  for (auto& t : threads) t.join();
}

}  // namespace autorig::testing
