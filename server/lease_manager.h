// Lease lifetimes.  The store holds which lease is current (the fencing token); this class
// holds when each lease expires, in memory, renewed by heartbeats: a lease not renewed
// for lease_timeout is lost and its job requeued (or failed at max_attempts, or cancelled
// when a cancel was pending) by sweep().  After a restart every RUNNING job's lease gets a
// fresh lease_timeout (recover()), so a pool that is still alive keeps its job.
// A lease held longer than max_runtime (0 = no limit) is cancelled (the job's cancel flag,
// reason "ran longer than …"): the pool checkpoints and finishes it CANCELLED, so a job that
// keeps reporting but never ends does not hold a pool forever.
#pragma once

#include "server/clock.h"
#include "server/job_store.h"

#include <absl/status/statusor.h>

#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace autorig::server {

class LeaseManager {
 public:
  LeaseManager(JobStore& store, const Clock& clock, Duration lease_timeout, Duration max_runtime = Duration::zero());

  absl::Status recover();
  absl::StatusOr<std::optional<LeaseGrant>> grant_next(const std::string& worker_id);
  // Renews current leases; lists cancel requests and leases that are no longer current.
  autorig::v1::HeartbeatResponse heartbeat(const autorig::v1::HeartbeatRequest& request);
  // Loses every lease past its expiry; returns the jobs after the change.
  std::vector<autorig::v1::Job> sweep();
  // Gives a lease up now (the pool went away); Aborted when not current.
  absl::StatusOr<autorig::v1::Job> lose(const std::string& lease_id, const std::string& reason);
  // Forgets the expiry of a lease that ended (FinishJob).
  void release(const std::string& lease_id);
  std::size_t active() const;

 private:
  JobStore& store_;
  const Clock& clock_;
  Duration lease_timeout_, max_runtime_;
  mutable std::mutex mu_;
  struct LeaseTimes {
    TimePoint expires;  // when it is lost unless renewed
    TimePoint granted;  // when granted (or recovered): the runtime limit counts from here
  };
  std::map<std::string, LeaseTimes> leases_;  // by lease id
};

}  // namespace autorig::server
