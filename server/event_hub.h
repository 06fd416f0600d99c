// Wakes the WatchJob streams of a job when its events or state change.  Subscribers are
// reference counted: notify() holds a reference while it calls out (without the hub's
// lock), so a stream that finishes concurrently is deleted only after the call returns.
#pragma once

#include <atomic>
#include <map>
#include <mutex>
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
  // Bounded: each job's watchers, each peer's and all of them (a WatchJob beyond →
  // RESOURCE_EXHAUSTED), so one client cannot take every stream.
  explicit EventHub(std::size_t max_per_job = 64, std::size_t max_total = 1024, std::size_t max_per_peer = 256)
      : max_per_job_(max_per_job), max_total_(max_total), max_per_peer_(max_per_peer) {}
  void set_limits(std::size_t max_per_job, std::size_t max_total, std::size_t max_per_peer);
  // False (and not subscribed) when the job, the peer or the hub has its maximum of
  // subscribers.  `peer`: who is asking (peer_host() of the call).
  bool subscribe(const std::string& job_id, const std::string& peer, JobSubscriber* subscriber);
  void unsubscribe(const std::string& job_id, JobSubscriber* subscriber);
  void notify(const std::string& job_id);
  // Tells every subscriber the server stops (streams end with UNAVAILABLE).
  void shutdown();
  std::size_t subscribers() const;

 private:
  mutable std::mutex mu_;
  std::size_t max_per_job_, max_total_, max_per_peer_, total_ = 0;  // total_: the sets' sizes summed
  // Each job's subscribers, with the peer each subscribed as (what unsubscribe gives back).
  std::map<std::string, std::map<JobSubscriber*, std::string>> subscribers_;
  std::map<std::string, std::size_t> per_peer_;  // peers with at least one subscriber
};

// The host part of a gRPC peer string: "ipv4:10.0.0.5:41234" → "ipv4:10.0.0.5",
// "ipv6:[::1]:5000" → "ipv6:[::1]"; a string without a port is returned as it is.  Every
// connection of one machine counts as one peer (behind a proxy: the proxy).
std::string peer_host(const std::string& peer);

}  // namespace autorig::server
