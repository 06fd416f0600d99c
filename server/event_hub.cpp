#include "server/event_hub.h"

#include <vector>

namespace autorig::server {

void EventHub::set_limits(std::size_t max_per_job, std::size_t max_total) {
  std::lock_guard lock(mu_);
  max_per_job_ = max_per_job;
  max_total_ = max_total;
}

bool EventHub::subscribe(const std::string& job_id, JobSubscriber* subscriber) {
  std::lock_guard lock(mu_);
  if (total_ >= max_total_) return false;
  std::set<JobSubscriber*>& set = subscribers_[job_id];
  if (set.size() >= max_per_job_) return false;
  total_ += set.insert(subscriber).second ? 1 : 0;
  return true;
}

void EventHub::unsubscribe(const std::string& job_id, JobSubscriber* subscriber) {
  std::lock_guard lock(mu_);
  auto it = subscribers_.find(job_id);
  if (it == subscribers_.end()) return;
  total_ -= it->second.erase(subscriber);
  if (it->second.empty()) subscribers_.erase(it);
}

void EventHub::notify(const std::string& job_id) {
  std::vector<JobSubscriber*> targets;
  {
    std::lock_guard lock(mu_);
    auto it = subscribers_.find(job_id);
    if (it == subscribers_.end()) return;
    for (JobSubscriber* s : it->second) {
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
    for (auto& [job, set] : subscribers_)
      for (JobSubscriber* s : set) {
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
