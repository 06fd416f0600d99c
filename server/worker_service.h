// The internal WorkerService (worker_service.proto) for rank 0 of each rig-worker pool.
// Every call needs a worker token when the server has one (--worker-tokens, else
// --tokens); see docs/server.md.
#pragma once

#include "autorig/v1/worker_service.grpc.pb.h"
#include "server/service_context.h"

namespace autorig::server {

class WorkerServiceImpl final : public autorig::v1::WorkerService::CallbackService {
 public:
  explicit WorkerServiceImpl(ServiceContext context) : ctx_(context) {}

  grpc::ServerUnaryReactor* Register(grpc::CallbackServerContext* context, const autorig::v1::RegisterRequest* request,
                                     autorig::v1::RegisterResponse* response) override;
  grpc::ServerUnaryReactor* PullWork(grpc::CallbackServerContext* context, const autorig::v1::PullWorkRequest* request,
                                     autorig::v1::PullWorkResponse* response) override;
  grpc::ServerUnaryReactor* CompletePredict(grpc::CallbackServerContext* context,
                                            const autorig::v1::CompletePredictRequest* request,
                                            autorig::v1::CompletePredictResponse* response) override;
  grpc::ServerUnaryReactor* Heartbeat(grpc::CallbackServerContext* context,
                                      const autorig::v1::HeartbeatRequest* request,
                                      autorig::v1::HeartbeatResponse* response) override;
  grpc::ServerUnaryReactor* ReportJobEvents(grpc::CallbackServerContext* context,
                                            const autorig::v1::ReportJobEventsRequest* request,
                                            autorig::v1::ReportJobEventsResponse* response) override;
  grpc::ServerReadReactor<autorig::v1::UploadJobArtifactRequest>* UploadJobArtifact(
      grpc::CallbackServerContext* context, autorig::v1::UploadJobArtifactResponse* response) override;
  grpc::ServerWriteReactor<autorig::v1::ArtifactChunk>* FetchArtifact(
      grpc::CallbackServerContext* context, const autorig::v1::DownloadArtifactRequest* request) override;
  grpc::ServerUnaryReactor* FinishJob(grpc::CallbackServerContext* context,
                                      const autorig::v1::FinishJobRequest* request,
                                      autorig::v1::FinishJobResponse* response) override;

 private:
  ServiceContext ctx_;
};

}  // namespace autorig::server
