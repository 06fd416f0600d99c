#include "server/worker_service.h"

#include "server/artifact_streams.h"
#include "server/grpc_status.h"
#include "server/rig_service.h"

#include "server/log_format.h"

#include <spdlog/spdlog.h>

namespace autorig::server {
namespace v1 = ::autorig::v1;
namespace {

// A long-polling PullWork: answered by the dispatcher (work or empty after wait_ms) or
// by a cancel, whichever claims the PendingPull first.
class PullReactor final : public grpc::ServerUnaryReactor {
 public:
  explicit PullReactor(std::shared_ptr<PendingPull> pull) : pull_(std::move(pull)) {}
  void OnCancel() override {
    auto pull = pull_;
    if (pull->claim()) Finish(grpc::Status::CANCELLED);
  }
  void OnDone() override { delete this; }

 private:
  std::shared_ptr<PendingPull> pull_;
};

}  // namespace

grpc::ServerUnaryReactor* WorkerServiceImpl::Register(grpc::CallbackServerContext* context,
                                                      const v1::RegisterRequest* request, v1::RegisterResponse* response) {
  if (absl::Status s = ctx_.worker_tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  if (request->ranks() == 0)
    return finish_unary(context, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "ranks must be at least 1"));
  const WorkerInfo info = ctx_.workers.add(*request);
  spdlog::info("event=worker_registered worker={} host={} ranks={} threads_per_rank={} version={} peer={}", info.id,
               info.hostname, info.ranks, info.threads_per_rank, info.version, context->peer());
  response->set_worker_id(info.id);
  response->set_heartbeat_interval_ms(static_cast<std::uint32_t>(ctx_.config.heartbeat_interval_ms));
  response->set_lease_timeout_ms(static_cast<std::uint32_t>(ctx_.config.lease_timeout_ms));
  response->set_max_batch_size(static_cast<std::uint32_t>(ctx_.config.max_batch_size));
  response->set_max_message_bytes(static_cast<std::uint64_t>(ctx_.config.max_message_bytes));
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* WorkerServiceImpl::PullWork(grpc::CallbackServerContext* context,
                                                      const v1::PullWorkRequest* request, v1::PullWorkResponse* response) {
  if (absl::Status s = ctx_.worker_tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  if (request->worker_id().empty())
    return finish_unary(context, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "worker_id is empty; Register first"));
  if (ctx_.workers.touch(request->worker_id()))
    spdlog::info("event=worker_adopted worker={} peer={}", request->worker_id(), context->peer());
  auto pull = std::make_shared<PendingPull>();
  pull->worker_id = request->worker_id();
  pull->accept_jobs = request->accept_jobs();
  const std::int64_t wait_ms = std::min<std::int64_t>(request->wait_ms(), ctx_.config.max_pull_wait_ms);
  pull->deadline = std::min(context->deadline(), ctx_.clock.now() + Millis(wait_ms));
  auto* reactor = new PullReactor(pull);
  pull->reply = [reactor, response](v1::PullWorkResponse&& work) {
    *response = std::move(work);
    reactor->Finish(grpc::Status::OK);
  };
  ctx_.dispatcher.add_pull(std::move(pull));
  return reactor;
}

grpc::ServerUnaryReactor* WorkerServiceImpl::CompletePredict(grpc::CallbackServerContext* context,
                                                             const v1::CompletePredictRequest* request,
                                                             v1::CompletePredictResponse*) {
  if (absl::Status s = ctx_.worker_tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  ctx_.workers.touch(request->worker_id());
  absl::Status s = ctx_.dispatcher.complete(*request);
  spdlog::info("event=batch_completed batch={} worker={} results={} compute_s={:.4f} code={}", request->batch_id(),
               request->worker_id(), request->results_size(), request->compute_seconds(), static_cast<int>(s.code()));
  return finish_unary(context, to_grpc(s));
}

grpc::ServerUnaryReactor* WorkerServiceImpl::Heartbeat(grpc::CallbackServerContext* context,
                                                       const v1::HeartbeatRequest* request,
                                                       v1::HeartbeatResponse* response) {
  if (absl::Status s = ctx_.worker_tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  if (!request->worker_id().empty()) ctx_.workers.touch(request->worker_id());
  *response = ctx_.leases.heartbeat(*request);
  for (const std::string& lost : response->lost_lease_ids())
    spdlog::warn("event=heartbeat_for_lost_lease worker={} lease={}", request->worker_id(), lost);
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* WorkerServiceImpl::ReportJobEvents(grpc::CallbackServerContext* context,
                                                             const v1::ReportJobEventsRequest* request,
                                                             v1::ReportJobEventsResponse*) {
  if (absl::Status s = ctx_.worker_tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  if (absl::Status s = ctx_.store.report(*request); !s.ok()) {
    spdlog::warn("event=report_rejected lease={} code={} error=\"{}\"", request->lease_id(), static_cast<int>(s.code()),
                 s.message());
    return finish_unary(context, to_grpc(s));
  }
  if (request->has_progress()) {
    absl::StatusOr<LeaseInfo> lease = ctx_.store.lease(request->lease_id());
    if (lease.ok()) ctx_.metrics.job_progress(lease->job_id, request->progress());
  }
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerReadReactor<v1::UploadJobArtifactRequest>* WorkerServiceImpl::UploadJobArtifact(
    grpc::CallbackServerContext* context, v1::UploadJobArtifactResponse* response) {
  return start_job_artifact_upload(ctx_, context, response);
}

grpc::ServerWriteReactor<v1::ArtifactChunk>* WorkerServiceImpl::FetchArtifact(
    grpc::CallbackServerContext* context, const v1::DownloadArtifactRequest* request) {
  return start_download(ctx_, ctx_.worker_tokens, context, request);
}

grpc::ServerUnaryReactor* WorkerServiceImpl::FinishJob(grpc::CallbackServerContext* context,
                                                       const v1::FinishJobRequest* request, v1::FinishJobResponse*) {
  if (absl::Status s = ctx_.worker_tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  absl::StatusOr<v1::Job> job = ctx_.store.finish(*request);
  if (!job.ok()) {
    spdlog::warn("event=finish_rejected lease={} code={} error=\"{}\"", request->lease_id(),
                 static_cast<int>(job.status().code()), job.status().message());
    return finish_unary(context, to_grpc(job.status()));
  }
  ctx_.leases.release(request->lease_id());
  spdlog::info("event=job_finished job={} lease={} state={} attempt={} error=\"{}\"", job->id(), request->lease_id(),
               v1::JobState_Name(job->state()), job->attempt(), job->error());
  return finish_unary(context, grpc::Status::OK);
}

}  // namespace autorig::server
