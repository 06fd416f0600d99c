#include "server/event_hub.h"

#include <vector>

namespace autorig::server {

void EventHub::set_limits(std::size_t max_per_job, std::size_t max_total, std::size_t max_per_peer) {
  std::lock_guard lock(mu_);
  max_per_job_ = max_per_job;
  max_total_ = max_total;
  max_per_peer_ = max_per_peer;
}

bool EventHub::subscribe(const std::string& job_id, const std::string& peer, JobSubscriber* subscriber) {
  std::lock_guard lock(mu_);
  if (total_ >= max_total_) return false;
  const auto peer_it = per_peer_.find(peer);
  if (peer_it != per_peer_.end() && peer_it->second >= max_per_peer_) return false;
  auto job_it = subscribers_.find(job_id);
  if (job_it != subscribers_.end() && job_it->second.size() >= max_per_job_) return false;
  if (subscribers_[job_id].emplace(subscriber, peer).second) {
    ++total_;
    ++per_peer_[peer];
  }
  return true;
}

void EventHub::unsubscribe(const std::string& job_id, JobSubscriber* subscriber) {
  std::lock_guard lock(mu_);
  auto it = subscribers_.find(job_id);
  if (it == subscribers_.end()) return;
  auto sub = it->second.find(subscriber);
  if (sub == it->second.end()) return;
  if (auto p = per_peer_.find(sub->second); p != per_peer_.end() && --p->second == 0) per_peer_.erase(p);
  it->second.erase(sub);
  --total_;
  if (it->second.empty()) subscribers_.erase(it);
}

std::string peer_host(const std::string& peer) {
  const std::size_t colon = peer.rfind(':');
  const std::size_t scheme = peer.find(':');
  if (colon == std::string::npos || colon == scheme) return peer;  // "unix:/path", no port
  if (peer.back() == ']') return peer;                             // "ipv6:[::1]" without a port
  return peer.substr(0, colon);
}

void EventHub::notify(const std::string& job_id) {
  std::vector<JobSubscriber*> targets;
  {
    std::lock_guard lock(mu_);
    auto it = subscribers_.find(job_id);
    if (it == subscribers_.end()) return;
    for (const auto& [s, peer] : it->second) {
      s->ref();
      targets.push_back(s);
    }
  }
  for (JobSubscriber* s : targets) {
    s->on_job_changed();
    s->unref();
  }
}

void EventHub::shutdown() {
  std::vector<JobSubscriber*> targets;
  {
    std::lock_guard lock(mu_);
    for (auto& [job, subs] : subscribers_)
      for (const auto& [s, peer] : subs) {
        s->ref();
        targets.push_back(s);
      }
  }
  for (JobSubscriber* s : targets) {
    s->on_shutdown();
    s->unref();
  }
}

std::size_t EventHub::subscribers() const {
  std::lock_guard lock(mu_);
  return total_;
}

}  // namespace autorig::server
