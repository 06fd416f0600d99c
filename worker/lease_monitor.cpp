#include "worker/status_text.h"
#include "worker/lease_monitor.h"

#include <spdlog/spdlog.h>

#include <algorithm>

namespace autorig::worker {

void LeaseMonitor::start(const std::string& worker_id) {
  set_worker_id(worker_id);
  if (!thread_.joinable()) thread_ = std::thread([this] { loop(); });
}

void LeaseMonitor::stop() {
  stop_.request();
  if (thread_.joinable()) thread_.join();
}

void LeaseMonitor::set_worker_id(const std::string& worker_id) {
  std::lock_guard lock(mu_);
  worker_id_ = worker_id;
}

void LeaseMonitor::set_lease(const std::string& lease_id) {
  std::lock_guard lock(mu_);
  lease_id_ = lease_id;
  last_progress_ = Clock::now();
  stalled_ = false;
  cancel_.store(false);
  lost_.store(false);
}

void LeaseMonitor::note_progress() {
  std::lock_guard lock(mu_);
  last_progress_ = Clock::now();
}

v1::HeartbeatRequest LeaseMonitor::next_request(Clock::time_point now) {
  v1::HeartbeatRequest request;
  std::lock_guard lock(mu_);
  request.set_worker_id(worker_id_);
  if (lease_id_.empty()) return request;
  if (stall_timeout_.count() > 0 && now - last_progress_ > stall_timeout_) {
    if (!stalled_) {
      stalled_ = true;
      lost_.store(true);
      spdlog::warn("event=lease_stalled worker={} lease={} no_progress_ms={} action=released", worker_id_, lease_id_,
                   std::chrono::duration_cast<std::chrono::milliseconds>(now - last_progress_).count());
    }
    return request;  // not renewed: the server's lease timeout gives the job to another pool
  }
  request.add_lease_ids(lease_id_);
  return request;
}

void LeaseMonitor::loop() {
  while (!stop_.wait_for(interval_)) beat();
}

void LeaseMonitor::beat() {
  const v1::HeartbeatRequest request = next_request(Clock::now());
  const std::string lease = request.lease_ids_size() > 0 ? request.lease_ids(0) : "";
  grpc::ClientContext context;
  link_.prepare(context, std::max(interval_, std::chrono::milliseconds(1000)));
  v1::HeartbeatResponse response;
  const absl::Status status = from_grpc(link_.stub().Heartbeat(&context, request, &response));
  if (!status.ok()) {
    // One line when the beats start failing, one when they recover (not one per beat).
    if (failures_++ == 0)
      spdlog::warn("event=heartbeat_failed worker={} lease={} code={} error=\"{}\"", request.worker_id(), lease,
                   static_cast<int>(status.code()), status_text(status));
    return;
  }
  if (failures_ > 0) spdlog::info("event=heartbeat_restored worker={} lease={} failed_beats={}", request.worker_id(), lease, failures_);
  failures_ = 0;
  std::lock_guard lock(mu_);
  if (lease.empty() || lease != lease_id_) return;  // the job ended meanwhile
  const auto has = [&](const auto& ids) { return std::find(ids.begin(), ids.end(), lease) != ids.end(); };
  if (has(response.cancel_lease_ids()) && !cancel_.exchange(true))
    spdlog::info("event=cancel_requested worker={} lease={}", request.worker_id(), lease);
  if (has(response.lost_lease_ids()) && !lost_.exchange(true))
    spdlog::warn("event=lease_lost worker={} lease={}", request.worker_id(), lease);
}

}  // namespace autorig::worker
