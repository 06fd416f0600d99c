#include "server/lease_manager.h"

#include "server/status_macros.h"

#include "server/log_format.h"

#include <absl/strings/str_cat.h>
#include <spdlog/spdlog.h>

namespace autorig::server {

LeaseManager::LeaseManager(JobStore& store, const Clock& clock, Duration lease_timeout, Duration max_runtime)
    : store_(store), clock_(clock), lease_timeout_(lease_timeout), max_runtime_(max_runtime) {}

absl::Status LeaseManager::recover() {
  AR_ASSIGN_OR_RETURN(std::vector<LeaseInfo> leases, store_.running_leases());
  const TimePoint expires = clock_.now() + lease_timeout_;
  std::lock_guard lock(mu_);
  for (const LeaseInfo& lease : leases) {
    leases_[lease.lease_id] = {expires, clock_.now()};  // the runtime limit restarts with the server
    spdlog::info("event=lease_recovered job={} lease={} worker={}", lease.job_id, lease.lease_id, lease.worker_id);
  }
  return absl::OkStatus();
}

absl::StatusOr<std::optional<LeaseGrant>> LeaseManager::grant_next(const std::string& worker_id) {
  AR_ASSIGN_OR_RETURN(std::optional<LeaseGrant> grant, store_.lease_next(worker_id));
  if (grant) {
    std::lock_guard lock(mu_);
    leases_[grant->lease_id] = {clock_.now() + lease_timeout_, clock_.now()};
  }
  return grant;
}

autorig::v1::HeartbeatResponse LeaseManager::heartbeat(const autorig::v1::HeartbeatRequest& request) {
  autorig::v1::HeartbeatResponse response;
  for (const std::string& lease_id : request.lease_ids()) {
    absl::StatusOr<LeaseInfo> lease = store_.lease(lease_id);
    if (!lease.ok()) {
      response.add_lost_lease_ids(lease_id);
      std::lock_guard lock(mu_);
      leases_.erase(lease_id);
      continue;
    }
    bool over_time = false;
    {
      std::lock_guard lock(mu_);
      LeaseTimes& times = leases_.try_emplace(lease_id, LeaseTimes{{}, clock_.now()}).first->second;
      times.expires = clock_.now() + lease_timeout_;
      over_time = max_runtime_ > Duration::zero() && clock_.now() - times.granted > max_runtime_;
    }
    if (over_time && !lease->cancel_requested) {
      const std::string reason = absl::StrCat("ran longer than max_job_runtime_ms ",
                                              std::chrono::duration_cast<std::chrono::milliseconds>(max_runtime_).count());
      if (absl::StatusOr<autorig::v1::Job> job = store_.cancel(lease->job_id, reason); job.ok()) {
        spdlog::warn("event=job_over_time job={} lease={} max_runtime_ms={}", lease->job_id, lease_id,
                     std::chrono::duration_cast<std::chrono::milliseconds>(max_runtime_).count());
        lease->cancel_requested = true;
      }
    }
    if (lease->cancel_requested) response.add_cancel_lease_ids(lease_id);
  }
  return response;
}

std::vector<autorig::v1::Job> LeaseManager::sweep() {
  std::vector<std::string> expired;
  {
    const TimePoint now = clock_.now();
    std::lock_guard lock(mu_);
    for (auto it = leases_.begin(); it != leases_.end();) {
      if (it->second.expires <= now) {
        expired.push_back(it->first);
        it = leases_.erase(it);
      } else {
        ++it;
      }
    }
  }
  std::vector<autorig::v1::Job> jobs;
  for (const std::string& lease_id : expired) {
    absl::StatusOr<autorig::v1::Job> job = store_.lose_lease(lease_id, "no heartbeat within the lease timeout");
    if (!job.ok()) {
      if (job.status().code() != absl::StatusCode::kAborted)
        spdlog::error("event=lease_expiry_failed lease={} error=\"{}\"", lease_id, job.status().message());
      continue;
    }
    spdlog::warn("event=lease_lost job={} lease={} attempt={} state={}", job->id(), lease_id, job->attempt(),
                 autorig::v1::JobState_Name(job->state()));
    jobs.push_back(std::move(*job));
  }
  return jobs;
}

absl::StatusOr<autorig::v1::Job> LeaseManager::lose(const std::string& lease_id, const std::string& reason) {
  release(lease_id);
  return store_.lose_lease(lease_id, reason);
}

void LeaseManager::release(const std::string& lease_id) {
  std::lock_guard lock(mu_);
  leases_.erase(lease_id);
}

std::size_t LeaseManager::active() const {
  std::lock_guard lock(mu_);
  return leases_.size();
}

}  // namespace autorig::server
