#include "server/work_dispatcher.h"

#include <absl/strings/str_cat.h>
#include "server/log_format.h"

#include <spdlog/spdlog.h>

#include <algorithm>

namespace autorig::server {
namespace v1 = ::autorig::v1;
namespace {

constexpr Duration kTick = std::chrono::milliseconds(100);  // housekeeping period at most

}  // namespace

WorkDispatcher::WorkDispatcher(const ServerConfig& config, const Clock& clock, IdGenerator& ids,
                               LeaseManager& leases, WorkerRegistry& workers, ModelCatalog& catalog,
                               ServerMetrics* metrics)
    : config_(config),
      clock_(clock),
      ids_(ids),
      leases_(leases),
      workers_(workers),
      catalog_(catalog),
      metrics_(metrics),
      queue_(static_cast<std::size_t>(config.queue_depth), static_cast<std::size_t>(config.max_batch_size),
             std::chrono::milliseconds(config.batch_delay_ms)) {}

WorkDispatcher::~WorkDispatcher() { stop(); }

void WorkDispatcher::start() {
  std::lock_guard lock(mu_);
  if (thread_.joinable()) return;
  thread_ = std::thread([this] { run(); });
}

void WorkDispatcher::stop() {
  std::vector<std::shared_ptr<PendingPull>> pulls;
  std::vector<std::shared_ptr<PendingPredict>> predicts;
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
    pulls.assign(pulls_.begin(), pulls_.end());
    pulls_.clear();
    predicts = queue_.take_batch();
    while (!queue_.empty()) {
      auto more = queue_.take_batch();
      predicts.insert(predicts.end(), more.begin(), more.end());
    }
    for (auto& [id, batch] : in_flight_) predicts.insert(predicts.end(), batch.items.begin(), batch.items.end());
    in_flight_.clear();
  }
  wake_.notify_all();
  drained_.notify_all();
  if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id()) thread_.join();
  for (auto& pull : pulls) pull->complete({});
  for (auto& p : predicts) p->complete(grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is shutting down"));
}

absl::Status WorkDispatcher::submit(std::shared_ptr<PendingPredict> p) {
  {
    std::lock_guard lock(mu_);
    if (draining_ || stopping_) return absl::UnavailableError("server is draining; retry on another server");
    if (absl::Status s = queue_.push(std::move(p)); !s.ok()) return s;
    wake_pending_ = true;
    if (metrics_ != nullptr) metrics_->queue_depth(static_cast<std::int64_t>(queue_.size()));
  }
  wake_.notify_one();
  return absl::OkStatus();
}

void WorkDispatcher::add_pull(std::shared_ptr<PendingPull> pull) {
  {
    std::lock_guard lock(mu_);
    if (!stopping_) {
      pulls_.push_back(pull);
      wake_pending_ = true;
      pull.reset();
    }
  }
  if (pull) {
    pull->complete({});  // stopping: an empty answer at once
    return;
  }
  wake_.notify_one();
}

void WorkDispatcher::jobs_changed() {
  jobs_maybe_queued_ = true;
  wake_pending_ = true;
  wake_.notify_one();
}

std::size_t WorkDispatcher::queued() const {
  std::lock_guard lock(mu_);
  return queue_.size();
}

std::size_t WorkDispatcher::in_flight() const {
  std::lock_guard lock(mu_);
  std::size_t n = 0;
  for (const auto& [id, batch] : in_flight_) n += batch.items.size();
  return n;
}

bool WorkDispatcher::drain(Duration timeout) {
  std::unique_lock lock(mu_);
  draining_ = true;
  return drained_.wait_for(lock, timeout, [&] { return stopping_ || (queue_.empty() && in_flight_.empty()); });
}

absl::Status WorkDispatcher::complete(const v1::CompletePredictRequest& request) {
  // Results may come in several calls (each item once); the batch stays in flight until
  // every item is answered, expired or requeued.
  std::vector<std::pair<std::shared_ptr<PendingPredict>, const v1::PredictItemResult*>> answers;
  ServingModels models;
  std::uint32_t batch_size = 0;
  {
    std::lock_guard lock(mu_);
    auto it = in_flight_.find(request.batch_id());
    if (it == in_flight_.end())
      return absl::NotFoundError(absl::StrCat("batch '", request.batch_id(), "' is not in flight (expired or unknown)"));
    InFlightBatch& batch = it->second;
    // Only the worker the batch was leased to may answer it (worker ids are unguessable,
    // server/ids.h): another caller cannot forge results for someone else's meshes.
    if (batch.worker_id != request.worker_id())
      return absl::PermissionDeniedError(absl::StrCat("batch '", request.batch_id(), "' is leased to another worker"));
    models = batch.models;
    batch_size = batch.size;
    for (const v1::PredictItemResult& result : request.results()) {
      auto item = std::find_if(batch.items.begin(), batch.items.end(),
                               [&](const auto& p) { return p->item.request_id() == result.request_id(); });
      if (item == batch.items.end()) continue;  // answered before, expired or unknown
      answers.emplace_back(std::move(*item), &result);
      batch.items.erase(item);
    }
    if (batch.items.empty()) in_flight_.erase(it);
    wake_pending_ = true;
  }
  wake_.notify_one();
  drained_.notify_all();
  const TimePoint now = clock_.now();
  for (auto& [p, result] : answers) {
    if (result->error_code() != 0) {
      p->complete(grpc::Status(static_cast<grpc::StatusCode>(result->error_code()), result->error_message()));
      continue;
    }
    v1::PredictResponse response = result->response();
    response.set_request_id(p->item.request_id());
    response.mutable_model()->set_skeleton_model_id(p->item.joints_size() > 0 ? "" : models.skeleton_model_id);
    response.mutable_model()->set_skin_model_id(models.skin_model_id);
    v1::Timings* t = response.mutable_timings();
    t->set_decode_seconds(p->decode_seconds);
    t->set_queue_seconds(seconds_between(p->enqueued, p->dispatched));
    if (t->compute_seconds() <= 0) t->set_compute_seconds(request.compute_seconds());
    t->set_total_seconds(seconds_between(p->received, now));
    response.set_batch_size(batch_size);
    for (const std::string& w : p->warnings) response.add_warnings(w);
    p->complete(grpc::Status::OK, std::move(response));
  }
  return absl::OkStatus();
}

void WorkDispatcher::run() {
  std::unique_lock lock(mu_);
  while (!stopping_) {
    std::vector<std::function<void()>> actions;
    const TimePoint next = step(actions);
    const bool idle = queue_.empty() && in_flight_.empty();
    lock.unlock();
    if (idle) drained_.notify_all();
    for (auto& action : actions) action();

    // A pool blocked in a long poll is alive even if its last call began long ago.
    std::vector<std::string> polling;
    lock.lock();
    for (const auto& pull : pulls_)
      if (!pull->done()) polling.push_back(pull->worker_id);
    lock.unlock();
    for (const std::string& worker : polling) workers_.touch(worker);

    // Housekeeping outside the lock: lost leases, silent pools.
    const std::vector<v1::Job> requeued = leases_.sweep();
    if (!requeued.empty()) {
      jobs_maybe_queued_ = true;
      if (metrics_ != nullptr)
        for (std::size_t i = 0; i < requeued.size(); ++i) metrics_->lease_lost();
    }
    const std::vector<std::string> gone = workers_.expire();
    const WorkerCounts counts = workers_.counts();
    if (metrics_ != nullptr) metrics_->workers(counts.workers, counts.ranks);

    lock.lock();
    for (const std::string& worker : gone) {
      spdlog::warn("event=worker_lost worker={}", worker);
      for (auto it = in_flight_.begin(); it != in_flight_.end();) {
        if (it->second.worker_id != worker) {
          ++it;
          continue;
        }
        std::vector<std::shared_ptr<PendingPredict>> items;
        for (auto& p : it->second.items)
          if (!p->done()) items.push_back(p);
        spdlog::warn("event=batch_requeued batch={} worker={} items={}", it->first, worker, items.size());
        queue_.push_front(std::move(items));
        it = in_flight_.erase(it);
      }
    }
    if (stopping_) break;
    const TimePoint now = clock_.now();
    const Duration wait = std::clamp<Duration>(next - now, Duration::zero(), kTick);
    wake_.wait_for(lock, wait, [&] { return stopping_ || wake_pending_.exchange(false); });
  }
}

TimePoint WorkDispatcher::step(std::vector<std::function<void()>>& actions) {
  const TimePoint now = clock_.now();
  TimePoint next = now + kTick;

  for (auto& p : queue_.expire(now)) {
    const double waited = seconds_between(p->enqueued, now);
    actions.push_back([p, waited] {
      p->complete(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                               absl::StrCat("deadline passed after ", waited, " s in the predict queue; not computed")));
    });
  }
  for (auto it = in_flight_.begin(); it != in_flight_.end();) {
    auto& items = it->second.items;
    for (auto& p : items) {
      if (!p->done() && p->deadline <= now)
        actions.push_back([p] {
          p->complete(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "deadline passed while a worker computed"));
        });
      else if (!p->done())
        next = std::min(next, p->deadline);
    }
    const bool all_due = std::all_of(items.begin(), items.end(), [&](const auto& p) { return p->done() || p->deadline <= now; });
    it = all_due ? in_flight_.erase(it) : std::next(it);
  }

  for (auto it = pulls_.begin(); it != pulls_.end();) {
    const std::shared_ptr<PendingPull>& pull = *it;
    if (pull->done()) {
      it = pulls_.erase(it);
      continue;
    }
    if (queue_.ready(now) && assign_batch(pull, now, actions)) {
      it = pulls_.erase(it);
      continue;
    }
    if (pull->accept_jobs && jobs_maybe_queued_ && !draining_) {
      absl::StatusOr<std::optional<LeaseGrant>> grant = leases_.grant_next(pull->worker_id);
      if (!grant.ok()) {
        spdlog::error("event=lease_grant_failed worker={} error=\"{}\"", pull->worker_id, grant.status().message());
      } else if (!grant->has_value()) {
        jobs_maybe_queued_ = false;
      } else {
        LeaseGrant g = std::move(**grant);
        spdlog::info("event=job_leased job={} lease={} worker={} attempt={} resume={}", g.job.id(), g.lease_id,
                     g.worker_id, g.job.attempt(), g.resume_checkpoint_artifact_id);
        v1::PullWorkResponse response;
        v1::JobLease* lease = response.mutable_lease();
        lease->set_lease_id(g.lease_id);
        *lease->mutable_job() = std::move(g.job);
        lease->set_resume_checkpoint_artifact_id(g.resume_checkpoint_artifact_id);
        if (lease->job().spec().has_batch_predict()) {
          // The job's pinned models (job_spec.h) → artifacts; a failure leaves them empty and
          // the worker fails the job saying so.
          const v1::BatchPredictJobSpec& batch = lease->job().spec().batch_predict();
          absl::StatusOr<ServingModels> models = catalog_.resolve_pair(batch.skeleton_model_id(), batch.skin_model_id());
          if (models.ok()) {
            v1::JobModels* m = lease->mutable_models();
            m->set_skeleton_model_id(models->skeleton_model_id);
            m->set_skeleton_artifact_id(models->skeleton_artifact_id);
            m->set_skin_model_id(models->skin_model_id);
            m->set_skin_artifact_id(models->skin_artifact_id);
          } else {
            spdlog::error("event=job_models_unresolved job={} lease={} error=\"{}\"", lease->job().id(),
                          g.lease_id, models.status().message());
          }
        }
        actions.push_back([this, pull, response = std::move(response)]() mutable {
          const std::string lease_id = response.lease().lease_id();
          if (!pull->complete(std::move(response))) {
            (void)leases_.lose(lease_id, "the worker went away before it received the lease");
            jobs_changed();
          }
        });
        it = pulls_.erase(it);
        continue;
      }
    }
    if (pull->deadline <= now) {
      actions.push_back([pull] { pull->complete({}); });
      it = pulls_.erase(it);
      continue;
    }
    next = std::min(next, pull->deadline);
    ++it;
  }
  if (!pulls_.empty())
    if (auto event = queue_.next_event()) next = std::min(next, *event);
  if (metrics_ != nullptr) metrics_->queue_depth(static_cast<std::int64_t>(queue_.size()));
  return next;
}

bool WorkDispatcher::assign_batch(const std::shared_ptr<PendingPull>& pull, TimePoint now,
                                  std::vector<std::function<void()>>& actions) {
  // Room for the batch in one PullWork message, with 64 KiB for the rest of the message.
  std::vector<std::shared_ptr<PendingPredict>> items =
      queue_.take_batch(static_cast<std::size_t>(config_.max_message_bytes) - (64u << 10));
  if (items.empty()) return false;
  const ServingModels models = catalog_.serving();
  const std::string batch_id = ids_.next("batch");
  v1::PullWorkResponse response;
  v1::PredictBatch* batch = response.mutable_predict();
  batch->set_batch_id(batch_id);
  batch->set_skeleton_model_id(models.skeleton_model_id);
  batch->set_skeleton_artifact_id(models.skeleton_artifact_id);
  batch->set_skin_model_id(models.skin_model_id);
  batch->set_skin_artifact_id(models.skin_artifact_id);
  for (auto& p : items) {
    p->dispatched = now;
    *batch->add_items() = p->item;
    if (metrics_ != nullptr) metrics_->queue_wait(seconds_between(p->enqueued, now));
  }
  if (metrics_ != nullptr) metrics_->batch_dispatched(items.size());
  spdlog::info("event=batch_dispatched batch={} worker={} size={} first_request={}", batch_id, pull->worker_id,
               items.size(), items.front()->item.request_id());
  const auto size = static_cast<std::uint32_t>(items.size());
  in_flight_[batch_id] = InFlightBatch{pull->worker_id, std::move(items), models, size};
  actions.push_back([this, pull, batch_id, response = std::move(response)]() mutable {
    if (pull->complete(std::move(response))) return;
    // The pull was cancelled meanwhile: the batch goes back to the front of the queue.
    std::lock_guard lock(mu_);
    auto it = in_flight_.find(batch_id);
    if (it == in_flight_.end()) return;
    queue_.push_front(std::move(it->second.items));
    in_flight_.erase(it);
    wake_pending_ = true;
  });
  return true;
}

}  // namespace autorig::server
