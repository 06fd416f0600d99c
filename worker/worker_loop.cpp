#include "worker/worker_loop.h"

#include "worker/command.h"
#include "worker/complete_split.h"
#include "worker/predict_response.h"
#include "worker/status_text.h"

#include <absl/strings/str_cat.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <functional>

namespace autorig::worker {
namespace {

using Clock = std::chrono::steady_clock;
constexpr auto kForever = std::chrono::hours(24 * 365);

// Every item of the batch answered with `status` (the batch could not be computed).
v1::CompletePredictRequest failed_batch(const v1::PredictBatch& batch, const absl::Status& status) {
  v1::CompletePredictRequest complete;
  for (const v1::PredictItem& item : batch.items()) *complete.add_results() = error_result(item.request_id(), status);
  complete.set_batch_id(batch.batch_id());
  return complete;
}

class GrpcJobSink final : public JobSink {
 public:
  // `progress`: called after every successful call (the lease's watchdog, LeaseMonitor).
  GrpcJobSink(ServerLink& link, ArtifactClient& artifacts, const StopFlag& stop, std::chrono::milliseconds patience,
              std::function<void()> progress)
      : link_(link), artifacts_(artifacts), stop_(stop), patience_(patience), progress_(std::move(progress)) {}
  absl::Status report(const v1::ReportJobEventsRequest& request) override {
    v1::ReportJobEventsResponse response;
    absl::Status status = link_.with_retry("ReportJobEvents", stop_, patience_, [&](grpc::ClientContext& c) {
      return link_.stub().ReportJobEvents(&c, request, &response);
    });
    if (status.ok()) progress_();
    return status;
  }
  absl::StatusOr<v1::Artifact> upload(const v1::JobArtifactHeader& header, const std::string& path) override {
    absl::StatusOr<v1::Artifact> artifact = artifacts_.upload(header, path);
    if (artifact.ok()) progress_();
    return artifact;
  }

 private:
  ServerLink& link_;
  ArtifactClient& artifacts_;
  const StopFlag& stop_;
  std::chrono::milliseconds patience_;
  std::function<void()> progress_;
};

}  // namespace

Coordinator::Coordinator(train::Communicator& comm, ServerLink& link, PredictRunner& predict, TrainRunner& train,
                         ModelResolver& resolver, ArtifactClient& artifacts, const StopFlag& stop,
                         CoordinatorOptions options)
    : comm_(comm), link_(link), predict_(predict), train_(train), resolver_(resolver), artifacts_(artifacts),
      stop_(stop), options_(std::move(options)) {}

void Coordinator::broadcast(CommandKind kind, std::string payload) {
  std::string bytes = encode_command({kind, std::move(payload)});
  comm_.broadcast(bytes, 0);
}

void Coordinator::cancel_pull() {
  std::lock_guard lock(pull_mu_);
  if (pull_context_ != nullptr) pull_context_->TryCancel();
}

absl::Status Coordinator::register_pool() {
  v1::RegisterResponse response;
  absl::Status status = link_.with_retry("Register", stop_, kForever, [&](grpc::ClientContext& c) {
    return link_.stub().Register(&c, options_.registration, &response);
  });
  if (!status.ok()) return status;
  worker_id_ = response.worker_id();
  if (response.max_batch_size() > 0) options_.batch.max_batch_size = response.max_batch_size();
  server_max_message_bytes_ = response.max_message_bytes();
  artifacts_.fit_uploads_to(server_max_message_bytes_);
  auto interval = options_.heartbeat_override.count() > 0
                      ? options_.heartbeat_override
                      : std::chrono::milliseconds(std::max<std::uint32_t>(response.heartbeat_interval_ms(), 100));
  if (!monitor_) {
    monitor_ = std::make_unique<LeaseMonitor>(link_, interval, options_.stall_timeout);
    monitor_->start(worker_id_);
  } else {
    monitor_->set_worker_id(worker_id_);
  }
  spdlog::info("event=registered worker={} server={} ranks={} threads_per_rank={} heartbeat_ms={} "
               "lease_timeout_ms={} max_batch_size={}",
               worker_id_, link_.options().address, options_.registration.ranks(),
               options_.registration.threads_per_rank(), interval.count(), response.lease_timeout_ms(),
               response.max_batch_size());
  return absl::OkStatus();
}

v1::CompletePredictRequest Coordinator::compute_batch(const v1::PredictBatch& batch) {
  if (!predict_.has_models(batch)) {
    absl::StatusOr<ModelBlobs> blobs = resolver_.resolve(batch);
    if (!blobs.ok()) {
      // Nothing was broadcast: rank 0 answers every item with the reason.
      spdlog::warn("event=models_unavailable worker={} batch={} error=\"{}\"", worker_id_, batch.batch_id(),
                   status_text(blobs.status()));
      return failed_batch(batch, blobs.status());
    }
    broadcast(CommandKind::kLoadModels, encode_model_blobs(*blobs));
    if (absl::Status s = predict_.load_models(*blobs); s.ok())
      spdlog::info("event=models_loaded worker={} key=\"{}\"", worker_id_, rigger_key(*blobs));
  }
  broadcast(CommandKind::kPredict, batch.SerializeAsString());
  std::optional<v1::CompletePredictRequest> done = predict_.run(batch);  // rank 0: always set
  if (done) return *std::move(done);
  const absl::Status lost = absl::InternalError("the batch's results did not reach rank 0");
  spdlog::error("event=batch_failed worker={} batch={} error=\"{}\"", worker_id_, batch.batch_id(), status_text(lost));
  return failed_batch(batch, lost);
}

void Coordinator::serve_batch(const v1::PredictBatch& batch) {
  const auto t0 = Clock::now();
  spdlog::info("event=batch_received worker={} batch={} items={} skeleton={} skin={}", worker_id_, batch.batch_id(),
               batch.items_size(), batch.skeleton_model_id(), batch.skin_model_id());
  // No exception ends the pool: it becomes every item's INTERNAL error.
  v1::CompletePredictRequest complete;
  try {
    complete = compute_batch(batch);
  } catch (const std::exception& e) {
    const absl::Status thrown = absl::InternalError(absl::StrCat("computing the batch failed: ", e.what()));
    spdlog::error("event=batch_failed worker={} batch={} error=\"{}\"", worker_id_, batch.batch_id(), status_text(thrown));
    complete = failed_batch(batch, thrown);
  }
  complete.set_worker_id(worker_id_);
  int errors = 0;
  for (const auto& r : complete.results()) errors += r.error_code() != 0;
  // Below the smaller of the two limits, less room for gRPC's own framing.
  std::uint64_t limit = static_cast<std::uint64_t>(link_.options().max_message_bytes);
  if (server_max_message_bytes_ > 0) limit = std::min(limit, server_max_message_bytes_);
  const auto parts = split_complete_predict(complete, std::max<std::uint64_t>(limit, 2048) - 1024);
  absl::Status status;
  for (const v1::CompletePredictRequest& part : parts) {
    v1::CompletePredictResponse response;
    status = link_.with_retry("CompletePredict", stop_, std::chrono::seconds(30), [&](grpc::ClientContext& c) {
      return link_.stub().CompletePredict(&c, part, &response);
    });
    if (!status.ok()) break;
  }
  if (parts.size() > 1)
    spdlog::info("event=batch_answer_split worker={} batch={} parts={}", worker_id_, batch.batch_id(), parts.size());
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  if (status.ok())
    spdlog::info("event=batch_completed worker={} batch={} items={} errors={} compute_s={:.4f} total_s={:.4f}",
                 worker_id_, batch.batch_id(), complete.results_size(), errors, complete.compute_seconds(), seconds);
  else
    spdlog::warn("event=batch_not_delivered worker={} batch={} code={} error=\"{}\"", worker_id_, batch.batch_id(),
                 static_cast<int>(status.code()), status_text(status));
}

void Coordinator::run_batch_job(const v1::JobLease& lease, JobContext& ctx) {
  BatchJobContext batch_ctx;
  batch_ctx.fetch = [this](const std::string& id) -> absl::StatusOr<FetchedArtifact> {
    absl::StatusOr<std::string> path = artifacts_.fetch(id);
    if (!path.ok()) return path.status();
    const v1::Artifact* described = artifacts_.described(id);
    return FetchedArtifact{*path, described != nullptr && !described->name().empty() ? described->name() : id};
  };
  batch_ctx.sink = ctx.sink;
  batch_ctx.lease = ctx.lease;
  batch_ctx.shutdown = ctx.shutdown;
  batch_ctx.finish = ctx.finish;
  batch_ctx.compute = [this](const v1::PredictBatch& batch) { return compute_batch(batch); };
  ctx.lease->set_lease(lease.lease_id());
  run_batch_predict(lease, options_.batch, batch_ctx);
  ctx.lease->clear_lease();
}

int Coordinator::run() {
  int exit_code = 0;
  Backoff backoff(std::chrono::milliseconds(100), std::chrono::milliseconds(5'000));
  absl::Status registered = register_pool();
  if (!registered.ok() && !stop_.requested()) {
    spdlog::error("event=register_refused server={} code={} error=\"{}\"", link_.options().address,
                  static_cast<int>(registered.code()), status_text(registered));
    exit_code = 2;
  }
  GrpcJobSink sink(link_, artifacts_, stop_, std::chrono::minutes(2), [this] {
    if (monitor_) monitor_->note_progress();
  });
  while (registered.ok() && !stop_.requested()) {
    v1::PullWorkRequest request;
    request.set_worker_id(worker_id_);
    request.set_wait_ms(static_cast<std::uint32_t>(options_.pull_wait.count()));
    request.set_accept_jobs(true);
    v1::PullWorkResponse work;
    grpc::Status grpc_status;
    {
      grpc::ClientContext context;
      link_.prepare(context, options_.pull_wait + std::chrono::seconds(10));
      {
        std::lock_guard lock(pull_mu_);
        pull_context_ = &context;
      }
      if (!stop_.requested()) grpc_status = link_.stub().PullWork(&context, request, &work);
      std::lock_guard lock(pull_mu_);
      pull_context_ = nullptr;
    }
    if (stop_.requested()) break;
    const absl::Status status = from_grpc(grpc_status);
    if (!status.ok()) {
      if (status.code() == absl::StatusCode::kNotFound || status.code() == absl::StatusCode::kFailedPrecondition) {
        spdlog::warn("event=worker_unknown worker={} error=\"{}\" action=register", worker_id_, status_text(status));
        registered = register_pool();
        continue;
      }
      const auto wait = backoff.next();
      spdlog::warn("event=pull_failed worker={} code={} retry_in_ms={} error=\"{}\"", worker_id_,
                   static_cast<int>(status.code()), wait.count(), status_text(status));
      stop_.wait_for(wait);
      continue;
    }
    backoff.reset();
    if (work.has_predict()) {
      serve_batch(work.predict());
    } else if (work.has_lease()) {
      JobContext ctx;
      ctx.artifacts = &artifacts_;
      ctx.sink = &sink;
      ctx.lease = monitor_.get();
      ctx.shutdown = &stop_;
      ctx.finish = [this](const v1::FinishJobRequest& r) {
        v1::FinishJobResponse response;
        return link_.with_retry("FinishJob", stop_, std::chrono::minutes(2),
                                [&](grpc::ClientContext& c) { return link_.stub().FinishJob(&c, r, &response); });
      };
      if (work.lease().job().spec().has_batch_predict())
        run_batch_job(work.lease(), ctx);
      else
        train_.run_lease(work.lease(), ctx);
    }
  }
  spdlog::info("event=stopping worker={} ranks={}", worker_id_, comm_.size());
  broadcast(CommandKind::kStop, "");
  if (monitor_) monitor_->stop();
  return exit_code;
}

void follow_commands(train::Communicator& comm, PredictRunner& predict, TrainRunner& train) {
  for (;;) {
    std::string bytes;
    comm.broadcast(bytes, 0);
    absl::StatusOr<Command> command = decode_command(bytes);
    if (!command.ok()) {
      // Only rank 0 sends commands; an undecodable one means the ranks run different builds.
      spdlog::critical("event=bad_command rank={} error=\"{}\"", comm.rank(), status_text(command.status()));
      std::abort();
    }
    switch (command->kind) {
      case CommandKind::kStop:
        spdlog::info("event=stop rank={}", comm.rank());
        return;
      case CommandKind::kLoadModels: {
        absl::StatusOr<ModelBlobs> blobs = decode_model_blobs(command->payload);
        if (blobs.ok()) (void)predict.load_models(*blobs);
        else (void)predict.fail_load(blobs.status());
        break;
      }
      case CommandKind::kPredict: {
        v1::PredictBatch batch;
        if (!batch.ParseFromString(command->payload)) spdlog::error("event=bad_batch rank={}", comm.rank());
        (void)predict.run(batch);
        break;
      }
      case CommandKind::kTrain:
        train.follow(command->payload);
        break;
    }
  }
}

}  // namespace autorig::worker
