// Rank 0's heartbeat thread.  Every heartbeat_interval it calls Heartbeat with the pool's
// current lease (none when idle: the beat still keeps the pool registered) and records the
// answer for the job's observer:
//   cancel_lease_ids ∋ lease → cancel_requested(): the job stops at its next step and
//                              finishes CANCELLED;
//   lost_lease_ids ∋ lease   → lost(): the job stops at once and reports nothing more.
// A failed heartbeat is logged and retried at the next beat: the server's lease timeout
// (several intervals) decides when a lease is gone, not the worker.
#pragma once

#include "worker/job_observer.h"
#include "worker/server_link.h"

#include <atomic>
#include <mutex>
#include <string>
#include <thread>

namespace autorig::worker {

class LeaseMonitor final : public LeaseFlags {
 public:
  LeaseMonitor(ServerLink& link, std::chrono::milliseconds interval) : link_(link), interval_(interval) {}
  ~LeaseMonitor() override { stop(); }

  void start(const std::string& worker_id);
  void stop();

  // The job's lease; flags are reset for a new lease.
  void set_lease(const std::string& lease_id);
  void clear_lease() { set_lease(""); }
  bool cancel_requested() const override { return cancel_.load(); }
  bool lost() const override { return lost_.load(); }
  // Marks the current lease lost (the server answered ABORTED on a job call).
  void mark_lost() override { lost_.store(true); }
  void set_worker_id(const std::string& worker_id);

  // One heartbeat now (the thread's body; public for tests).
  void beat();

 private:
  void loop();

  ServerLink& link_;
  std::chrono::milliseconds interval_;
  std::mutex mu_;
  std::string worker_id_, lease_id_;
  std::atomic<bool> cancel_{false}, lost_{false};
  int failures_ = 0;  // consecutive failed beats (the heartbeat thread's)
  StopFlag stop_;
  std::thread thread_;
};

}  // namespace autorig::worker
