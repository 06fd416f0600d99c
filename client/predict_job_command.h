// rigctl predict-job PATH|DATASET_ID [-o OUT] [--glb | --fbx] [--top-k K] [--seed S]
//                    [--naming vrm|mixamo] [--skeleton-model ID] [--skin-model ID]
//                    [--key K] [--detach] [--json]
//   A batch-prediction job: PATH (a directory of meshes, zipped here first, or a zip / one
//   mesh file) is uploaded as a dataset, or DATASET_ID names one already uploaded; then
//   SubmitJob, the live progress (meshes done of total) until the job ends, and its result
//   archive downloaded: `-o X.zip` writes the archive, `-o DIR` unpacks it (default: the
//   archive's name in the current directory).  --glb: each mesh's rigged file (its own scene,
//   docs/export.md); --fbx: an FBX of it instead.  --key is the idempotency key (generated when
//   absent).  Exit statuses as `train`: 0 succeeded, 8 failed or cancelled (service_client.h).
#pragma once

#include "autorig/v1/rig_service.pb.h"

#include <string>
#include <vector>

namespace autorig::client {

int run_predict_job(const std::vector<std::string>& args);

// A batch job's result archive: its first "result" artifact, or nullptr.
const autorig::v1::Artifact* result_artifact(const autorig::v1::Job& job);

// Unpacks a zip archive into `dir` (created); member names are checked
// (core/io/zip_writer.h check_zip_member_name), so nothing lands outside `dir`.  Returns the
// number of files written; throws CommandError.
int unpack_archive(const std::string& archive_path, const std::string& dir);

}  // namespace autorig::client
