#include "server/worker_registry.h"

namespace autorig::server {

WorkerRegistry::WorkerRegistry(const Clock& clock, IdGenerator& ids, Duration timeout)
    : clock_(clock), ids_(ids), timeout_(timeout) {}

WorkerInfo WorkerRegistry::add(const autorig::v1::RegisterRequest& request) {
  WorkerInfo info;
  info.id = ids_.next("worker");
  info.hostname = request.hostname();
  info.version = request.version();
  info.ranks = request.ranks();
  info.threads_per_rank = request.threads_per_rank();
  info.last_seen = clock_.now();
  std::lock_guard lock(mu_);
  workers_[info.id] = info;
  return info;
}

bool WorkerRegistry::touch(const std::string& worker_id) {
  std::lock_guard lock(mu_);
  auto [it, inserted] = workers_.try_emplace(worker_id);
  if (inserted) {
    it->second.id = worker_id;
    it->second.ranks = 1;  // unknown until it registers again; at least rank 0 talks to us
  }
  it->second.last_seen = clock_.now();
  return inserted;
}

std::vector<std::string> WorkerRegistry::expire() {
  const TimePoint now = clock_.now();
  std::vector<std::string> gone;
  std::lock_guard lock(mu_);
  for (auto it = workers_.begin(); it != workers_.end();) {
    if (now - it->second.last_seen >= timeout_) {
      gone.push_back(it->first);
      it = workers_.erase(it);
    } else {
      ++it;
    }
  }
  return gone;
}

WorkerCounts WorkerRegistry::counts() const {
  std::lock_guard lock(mu_);
  WorkerCounts c;
  for (const auto& [id, w] : workers_) {
    ++c.workers;
    c.ranks += w.ranks;
  }
  return c;
}

}  // namespace autorig::server
