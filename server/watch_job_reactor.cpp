#include "server/watch_job_reactor.h"

#include "server/grpc_status.h"

#include "server/log_format.h"

#include <spdlog/spdlog.h>

#include <string>
#include <utility>

namespace autorig::server {
namespace v1 = ::autorig::v1;
namespace {
constexpr int kEventsPerRead = 64;
}

WatchJobReactor::WatchJobReactor(ServiceContext ctx, std::string job_id, std::string peer, std::uint64_t after_sequence)
    : ctx_(ctx), job_id_(std::move(job_id)), peer_(std::move(peer)), last_sent_(after_sequence) {}

void WatchJobReactor::start() {
  absl::StatusOr<v1::Job> job = ctx_.store.get(job_id_);
  if (!job.ok()) {
    finish(to_grpc(job.status()));
    return;
  }
  if (!ctx_.hub.subscribe(job_id_, peer_, this)) {
    finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        "too many WatchJob streams (max_watchers_per_job " +
                            std::to_string(ctx_.config.max_watchers_per_job) + ", max_watchers_per_peer " +
                            std::to_string(ctx_.config.max_watchers_per_peer) + ", max_watchers " +
                            std::to_string(ctx_.config.max_watchers) + "); poll GetJob or retry later"));
    return;
  }
  {
    std::lock_guard lock(mu_);
    subscribed_ = true;
    max_age_timer_ = ctx_.stream_timer.add(std::chrono::milliseconds(ctx_.config.max_watch_ms), [this] {
      finish(grpc::Status(grpc::StatusCode::UNAVAILABLE,
                          "WatchJob stream reached max_watch_ms " + std::to_string(ctx_.config.max_watch_ms) +
                              "; resume with after_sequence"));
    });
  }
  spdlog::info("event=watch_started job={} after_sequence={}", job_id_, last_sent_);
  pump();
}

void WatchJobReactor::pump() {
  std::unique_lock lock(mu_);
  if (finished_ || writing_) return;
  if (buffer_.empty()) {
    // State first, then events: a terminal state read here has its event already stored.
    absl::StatusOr<v1::Job> job = ctx_.store.get(job_id_);
    absl::StatusOr<std::vector<v1::JobEvent>> events = ctx_.store.events_after(job_id_, last_sent_, kEventsPerRead);
    if (!job.ok() || !events.ok()) {
      lock.unlock();
      finish(to_grpc(!job.ok() ? job.status() : events.status()));
      return;
    }
    if (events->empty()) {
      if (is_terminal(job->state())) {
        lock.unlock();
        finish(grpc::Status::OK);
      }
      return;  // wait for the hub
    }
    buffer_.assign(std::make_move_iterator(events->begin()), std::make_move_iterator(events->end()));
  }
  current_ = std::move(buffer_.front());
  buffer_.pop_front();
  writing_ = true;
  lock.unlock();
  StartWrite(&current_);
}

void WatchJobReactor::OnWriteDone(bool ok) {
  std::optional<grpc::Status> deferred;
  {
    std::lock_guard lock(mu_);
    writing_ = false;
    if (ok) last_sent_ = current_.sequence();
    deferred = std::exchange(finish_after_write_, std::nullopt);
  }
  if (deferred) {
    Finish(*deferred);  // finished_ is already set: nothing else writes
    return;
  }
  if (!ok) {
    finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
    return;
  }
  pump();
}

void WatchJobReactor::finish(const grpc::Status& status) {
  {
    std::lock_guard lock(mu_);
    if (finished_) return;
    finished_ = true;
    if (writing_) {  // Finish after the outstanding write has seen its reaction
      finish_after_write_ = status;
      return;
    }
    finish_after_write_.reset();
  }
  Finish(status);
}

void WatchJobReactor::OnCancel() { finish(grpc::Status::CANCELLED); }

void WatchJobReactor::on_shutdown() {
  finish(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down; resume with after_sequence"));
}

void WatchJobReactor::OnDone() {
  bool subscribed;
  StreamTimer::Id timer;
  {
    std::lock_guard lock(mu_);
    subscribed = subscribed_;
    timer = max_age_timer_;
  }
  ctx_.stream_timer.remove(timer);  // waits out a running expiry, which holds no reference
  if (subscribed) ctx_.hub.unsubscribe(job_id_, this);
  spdlog::info("event=watch_ended job={} last_sequence={}", job_id_, last_sent_);
  unref();
}

}  // namespace autorig::server
