// RigService: jobs and artifacts.
#include "server/artifact_streams.h"
#include "server/grpc_status.h"
#include "server/job_spec.h"
#include "server/rig_service.h"
#include "server/watch_job_reactor.h"

#include "server/log_format.h"

#include <spdlog/spdlog.h>

namespace autorig::server {
namespace v1 = ::autorig::v1;

grpc::ServerUnaryReactor* RigServiceImpl::SubmitJob(grpc::CallbackServerContext* context,
                                                    const v1::SubmitJobRequest* request,
                                                    v1::SubmitJobResponse* response) {
  if (absl::Status s = ctx_.tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  if (ctx_.draining.load())
    return finish_unary(context, grpc::Status(grpc::StatusCode::UNAVAILABLE, "server is draining"));
  absl::StatusOr<v1::JobSpec> spec = validate_submit(*request, ctx_.store, ctx_.catalog);
  if (!spec.ok()) {
    spdlog::info("event=job_rejected key={} error=\"{}\"", request->idempotency_key(), spec.status().message());
    return finish_unary(context, to_grpc(spec.status()));
  }
  // The stored spec: a batch job's models pinned (job_spec.h).
  absl::StatusOr<SubmitResult> result =
      ctx_.store.submit(request->idempotency_key(), *spec, static_cast<int>(ctx_.config.max_attempts), &request->spec());
  if (!result.ok()) return finish_unary(context, to_grpc(result.status()));
  spdlog::info("event=job_submitted job={} kind={} created={} key={} peer={}", result->job.id(),
               v1::JobKind_Name(result->job.kind()), result->created, request->idempotency_key(), context->peer());
  if (result->created) ctx_.dispatcher.jobs_changed();
  response->set_job_id(result->job.id());
  response->set_created(result->created);
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerWriteReactor<v1::JobEvent>* RigServiceImpl::WatchJob(grpc::CallbackServerContext* context,
                                                                 const v1::WatchJobRequest* request) {
  auto* reactor = new WatchJobReactor(ctx_, request->job_id(), peer_host(context->peer()), request->after_sequence());
  reactor->start();
  return reactor;
}

grpc::ServerUnaryReactor* RigServiceImpl::GetJob(grpc::CallbackServerContext* context, const v1::GetJobRequest* request,
                                                 v1::Job* response) {
  absl::StatusOr<v1::Job> job = ctx_.store.get(request->job_id());
  if (!job.ok()) return finish_unary(context, to_grpc(job.status()));
  *response = std::move(*job);
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* RigServiceImpl::ListJobs(grpc::CallbackServerContext* context,
                                                   const v1::ListJobsRequest* request, v1::ListJobsResponse* response) {
  if (request->limit() > 1000)
    return finish_unary(context, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "limit: at most 1000"));
  if (!v1::JobState_IsValid(request->state()))
    return finish_unary(context, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "state: unknown value"));
  if (!v1::JobView_IsValid(request->view()))
    return finish_unary(context, grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "view: unknown value"));
  const int limit = request->limit() == 0 ? 50 : static_cast<int>(request->limit());
  // A page stays well inside one message, whatever its jobs' specs weigh.
  absl::StatusOr<v1::ListJobsResponse> jobs =
      ctx_.store.list(request->state(), limit, request->page_token(), static_cast<std::size_t>(ctx_.config.max_message_bytes / 4),
                      request->view() == v1::JOB_VIEW_SUMMARY);
  if (!jobs.ok()) return finish_unary(context, to_grpc(jobs.status()));
  *response = std::move(*jobs);
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* RigServiceImpl::CancelJob(grpc::CallbackServerContext* context,
                                                    const v1::CancelJobRequest* request, v1::Job* response) {
  if (absl::Status s = ctx_.tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  absl::StatusOr<v1::Job> job = ctx_.store.cancel(request->job_id(), "cancelled by a client");
  if (!job.ok()) return finish_unary(context, to_grpc(job.status()));
  spdlog::info("event=job_cancel_requested job={} state={} peer={}", job->id(), v1::JobState_Name(job->state()),
               context->peer());
  *response = std::move(*job);
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* RigServiceImpl::DeleteJob(grpc::CallbackServerContext* context,
                                                    const v1::DeleteJobRequest* request,
                                                    v1::DeleteJobResponse* response) {
  if (absl::Status s = ctx_.tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  absl::StatusOr<Deletion> deletion = ctx_.retention.delete_job(request->job_id());
  if (!deletion.ok()) return finish_unary(context, to_grpc(deletion.status()));
  for (const v1::Artifact& a : deletion->deleted) response->add_deleted_artifact_ids(a.id());
  for (const std::string& id : deletion->kept) response->add_kept_artifact_ids(id);
  response->set_freed_bytes(deletion->bytes());
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* RigServiceImpl::DeleteArtifact(grpc::CallbackServerContext* context,
                                                         const v1::DeleteArtifactRequest* request,
                                                         v1::DeleteArtifactResponse* response) {
  if (absl::Status s = ctx_.tokens.check(*context); !s.ok()) return finish_unary(context, to_grpc(s));
  absl::StatusOr<Deletion> deletion = ctx_.retention.delete_artifact(request->artifact_id());
  if (!deletion.ok()) return finish_unary(context, to_grpc(deletion.status()));
  response->set_freed_bytes(deletion->bytes());
  return finish_unary(context, grpc::Status::OK);
}

grpc::ServerReadReactor<v1::UploadDatasetRequest>* RigServiceImpl::UploadDataset(grpc::CallbackServerContext* context,
                                                                                  v1::UploadDatasetResponse* response) {
  return start_dataset_upload(ctx_, context, response);
}

grpc::ServerWriteReactor<v1::ArtifactChunk>* RigServiceImpl::DownloadArtifact(
    grpc::CallbackServerContext* context, const v1::DownloadArtifactRequest* request) {
  return start_download(ctx_, ctx_.tokens, context, request);
}

}  // namespace autorig::server
