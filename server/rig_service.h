// The public RigService on the gRPC callback API.  Predict: rig_service.cpp (admission,
// decoding on the decode pool, the dispatcher's queue); jobs: rig_service_jobs.cpp;
// WatchJob: watch_job_reactor.h; UploadDataset / DownloadArtifact: artifact_streams.h;
// DeleteJob / DeleteArtifact: retention.h.
#pragma once

#include "autorig/v1/rig_service.grpc.pb.h"
#include "server/service_context.h"

namespace autorig::server {

class RigServiceImpl final : public autorig::v1::RigService::CallbackService {
 public:
  explicit RigServiceImpl(ServiceContext context) : ctx_(context) {}

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* context, const autorig::v1::PredictRequest* request,
                                    autorig::v1::PredictResponse* response) override;
  grpc::ServerUnaryReactor* SubmitJob(grpc::CallbackServerContext* context,
                                      const autorig::v1::SubmitJobRequest* request,
                                      autorig::v1::SubmitJobResponse* response) override;
  grpc::ServerWriteReactor<autorig::v1::JobEvent>* WatchJob(grpc::CallbackServerContext* context,
                                                            const autorig::v1::WatchJobRequest* request) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* context, const autorig::v1::GetJobRequest* request,
                                   autorig::v1::Job* response) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* context, const autorig::v1::ListJobsRequest* request,
                                     autorig::v1::ListJobsResponse* response) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* context,
                                      const autorig::v1::CancelJobRequest* request, autorig::v1::Job* response) override;
  grpc::ServerUnaryReactor* DeleteJob(grpc::CallbackServerContext* context,
                                      const autorig::v1::DeleteJobRequest* request,
                                      autorig::v1::DeleteJobResponse* response) override;
  grpc::ServerUnaryReactor* DeleteArtifact(grpc::CallbackServerContext* context,
                                           const autorig::v1::DeleteArtifactRequest* request,
                                           autorig::v1::DeleteArtifactResponse* response) override;
  grpc::ServerReadReactor<autorig::v1::UploadDatasetRequest>* UploadDataset(
      grpc::CallbackServerContext* context, autorig::v1::UploadDatasetResponse* response) override;
  grpc::ServerWriteReactor<autorig::v1::ArtifactChunk>* DownloadArtifact(
      grpc::CallbackServerContext* context, const autorig::v1::DownloadArtifactRequest* request) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const autorig::v1::ListModelsRequest* request,
                                       autorig::v1::ListModelsResponse* response) override;
  grpc::ServerUnaryReactor* SetServingModel(grpc::CallbackServerContext* context,
                                            const autorig::v1::SetServingModelRequest* request,
                                            autorig::v1::SetServingModelResponse* response) override;

 private:
  ServiceContext ctx_;
};

// Finishes a unary call at once through the context's default reactor.
grpc::ServerUnaryReactor* finish_unary(grpc::CallbackServerContext* context, const grpc::Status& status);

// A short peer description for logs.
std::string peer_of(const grpc::CallbackServerContext* context);

}  // namespace autorig::server
