// Rank 0's heartbeat thread.  Every heartbeat_interval it calls Heartbeat with the pool's
// current lease (none when idle: the beat still keeps the pool registered) and records the
// answer for the job's observer:
//   cancel_lease_ids ∋ lease → cancel_requested(): the job stops at its next step and
//                              finishes CANCELLED;
//   lost_lease_ids ∋ lease   → lost(): the job stops at once and reports nothing more.
// A failed heartbeat is logged and retried at the next beat: the server's lease timeout
// (several intervals) decides when a lease is gone, not the worker.
//
// A heartbeat proves the process alive, not the job moving.  So the job reports progress
// (note_progress: every successful event report or upload), and a lease with none for
// `stall_timeout` is given up: no longer named in the beats (the server times it out and
// requeues the job) and marked lost (the job stops if it ever wakes).  A rank stuck in a
// collective or a step that never ends no longer holds its job forever.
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
  using Clock = std::chrono::steady_clock;
  // stall_timeout 0: no watchdog.
  LeaseMonitor(ServerLink& link, std::chrono::milliseconds interval,
               std::chrono::milliseconds stall_timeout = std::chrono::milliseconds(0))
      : link_(link), interval_(interval), stall_timeout_(stall_timeout) {}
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

  // The job moved (an event reported, an artifact uploaded).
  void note_progress();

  // One heartbeat now (the thread's body; public for tests).
  void beat();
  // The request of a beat at `now`: the lease, unless it stalled (then marked lost).
  v1::HeartbeatRequest next_request(Clock::time_point now);

 private:
  void loop();

  ServerLink& link_;
  std::chrono::milliseconds interval_, stall_timeout_;
  std::mutex mu_;
  std::string worker_id_, lease_id_;
  Clock::time_point last_progress_;  // of the current lease (set_lease counts as progress)
  bool stalled_ = false;
  std::atomic<bool> cancel_{false}, lost_{false};
  int failures_ = 0;  // consecutive failed beats (the heartbeat thread's)
  StopFlag stop_;
  std::thread thread_;
};

}  // namespace autorig::worker
