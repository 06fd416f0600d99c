// Rank 0's run of a batch-prediction lease: every mesh of an uploaded dataset rigged with the
// job's pinned models, in chunks computed like Predict batches (split over the ranks), into
// one result archive.
//
//   1. fetch the dataset artifact, unpack it (unpack_dataset) under
//      <cache>/jobs/<job>/<lease>/meshes; the meshes are the files with an extension the
//      importer reads (core/mesh/import.h supported_extensions), sorted by name; none → FAILED;
//   2. chunks of at most max_batch_size meshes: each file imported here (import_asset with
//      the limits; a file that does not import is that mesh's error), the rest sent as one
//      v1::PredictBatch (batch_id "<job>/<chunk>", the lease's models, the spec's options)
//      through `compute` — the Coordinator's predict path: models loaded if needed, kPredict
//      broadcast, each rank rigs its share;
//   3. after each chunk a progress event (step = meshes done, steps = meshes total, metrics
//      meshes_done / meshes_failed), then: cancel → FinishJob(CANCELLED); lease lost →
//      abandon; shutdown → leave without a word: the lease expires and the next attempt
//      starts from scratch (predicting is deterministic for a seed, so it redoes the same);
//   4. the archive (core/io/zip_writer.h): per rigged mesh <stem>/predict_skeleton.npy (22, 3),
//      <stem>/predict_skin.npy (N, 22), <stem>/transformed_vertices.npy (N, 3) (the competition
//      layout, proto/convert/predict_layout.h), <stem>.glb when options.return_glb; and
//      results.json listing every input file (status "ok" or the error code's name, message,
//      vertices, seconds, model ids).  Uploaded as a "result" artifact, then FinishJob
//      SUCCEEDED with metrics {meshes, failed, seconds}; every mesh failed → FAILED naming
//      the first error.  A bad mesh never stops the others.
#pragma once

#include "autorig/v1/worker_service.pb.h"
#include "core/mesh/asset.h"
#include "worker/job_observer.h"
#include "worker/stop_flag.h"
#include "worker/train_job.h"

#include <absl/status/statusor.h>

#include <cstdint>
#include <functional>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

namespace autorig::worker {

struct BatchPredictOptions {
  std::string cache_dir;             // jobs/<job>/<lease>/ under it, removed afterwards
  std::uint32_t max_batch_size = 8;  // meshes per chunk (the server's RegisterResponse)
  UnpackLimits unpack;
  mesh::ImportLimits import;         // per mesh file
};

struct FetchedArtifact {
  std::string path;  // local file
  std::string name;  // the artifact's file name (decides zip or single file)
};

// Rank 0's connection for the job (the real one: worker_loop.cpp; tests fake every piece).
struct BatchJobContext {
  std::function<absl::StatusOr<FetchedArtifact>(const std::string& artifact_id)> fetch;
  JobSink* sink = nullptr;
  LeaseFlags* lease = nullptr;
  const StopFlag* shutdown = nullptr;
  std::function<absl::Status(const v1::FinishJobRequest&)> finish;
  // One chunk through the pool; the results in the batch's item order.
  std::function<v1::CompletePredictRequest(const v1::PredictBatch&)> compute;
};

// The mesh files of an unpacked dataset directory, file names sorted (no recursion: the
// dataset is unpacked flat).
std::vector<std::string> list_mesh_files(const std::string& dir, std::vector<std::string>* skipped = nullptr);

// The result names given so far: hashed, with the next number to try per stem, so naming n
// files of one stem costs O(n), not O(n²) finds in a list.
struct TakenStems {
  std::unordered_set<std::string> names;
  std::unordered_map<std::string, int> next_number;  // stem → the next "-N" to try
};

// A member-name-safe directory name for a mesh file, unique among `taken` (added to it).
std::string result_stem(const std::string& file_name, TakenStems& taken);

// The whole lease, through FinishJob (or silence: lease lost, shutdown).
void run_batch_predict(const v1::JobLease& lease, const BatchPredictOptions& options, BatchJobContext& ctx);

}  // namespace autorig::worker
