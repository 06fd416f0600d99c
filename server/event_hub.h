// Wakes the WatchJob streams of a job when its events or state change.  Subscribers are
// reference counted: notify() holds a reference while it calls out (without the hub's
// lock), so a stream that finishes concurrently is deleted only after the call returns.
#pragma once

#include <atomic>
#include <map>
#include <mutex>
#include <set>
#include <string>

namespace autorig::server {

class JobSubscriber {
 public:
  void ref() { refs_.fetch_add(1, std::memory_order_relaxed); }
  void unref() {
    if (refs_.fetch_sub(1, std::memory_order_acq_rel) == 1) delete this;
  }
  virtual void on_job_changed() = 0;
  virtual void on_shutdown() = 0;

 protected:
  virtual ~JobSubscriber() = default;

 private:
  std::atomic<int> refs_{1};  // the owner's (the gRPC reactor until OnDone)
};

class EventHub {
 public:
  // Bounded: each job's watchers and all of them (a WatchJob beyond → RESOURCE_EXHAUSTED).
  explicit EventHub(std::size_t max_per_job = 64, std::size_t max_total = 1024)
      : max_per_job_(max_per_job), max_total_(max_total) {}
  void set_limits(std::size_t max_per_job, std::size_t max_total);
  // False (and not subscribed) when the job or the hub has its maximum of subscribers.
  bool subscribe(const std::string& job_id, JobSubscriber* subscriber);
  void unsubscribe(const std::string& job_id, JobSubscriber* subscriber);
  void notify(const std::string& job_id);
  // Tells every subscriber the server stops (streams end with UNAVAILABLE).
  void shutdown();
  std::size_t subscribers() const;

 private:
  mutable std::mutex mu_;
  std::size_t max_per_job_, max_total_, total_ = 0;  // total_: the sets' sizes summed
  std::map<std::string, std::set<JobSubscriber*>> subscribers_;
};

}  // namespace autorig::server
