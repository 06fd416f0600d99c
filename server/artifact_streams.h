// The chunked artifact streams:
//   UploadDataset (RigService) and UploadJobArtifact (WorkerService): first message the
//     header, then chunks; the bytes go to DATA/tmp, are checked against total_bytes and
//     sha256 (required for job artifacts, optional for datasets), then renamed into place
//     and recorded.  Over max_upload_bytes → RESOURCE_EXHAUSTED; a job artifact whose lease
//     is not current → ABORTED (before and after the bytes).
//   DownloadArtifact (RigService) and FetchArtifact (WorkerService): the artifact's
//     description in the first message, then chunk_bytes pieces from `offset`.
#pragma once

#include "autorig/v1/rig_service.grpc.pb.h"
#include "autorig/v1/worker_service.grpc.pb.h"
#include "server/service_context.h"

namespace autorig::server {

grpc::ServerReadReactor<autorig::v1::UploadDatasetRequest>* start_dataset_upload(
    ServiceContext ctx, grpc::CallbackServerContext* context, autorig::v1::UploadDatasetResponse* response);

grpc::ServerReadReactor<autorig::v1::UploadJobArtifactRequest>* start_job_artifact_upload(
    ServiceContext ctx, grpc::CallbackServerContext* context, autorig::v1::UploadJobArtifactResponse* response);

// `tokens`: the RigService tokens for DownloadArtifact, the worker tokens for FetchArtifact.
grpc::ServerWriteReactor<autorig::v1::ArtifactChunk>* start_download(ServiceContext ctx, const TokenSet& tokens,
                                                                     grpc::CallbackServerContext* context,
                                                                     const autorig::v1::DownloadArtifactRequest* request);

}  // namespace autorig::server
