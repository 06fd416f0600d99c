// The predict path of every rank: load models (Command kLoadModels) and rig a batch's share
// (Command kPredict), the results gathered at rank 0.
//
//   rank r rigs items share_of(B, ranks, r) of the batch in one Rigger::rig call (one network
//   forward for its share); a share that fails as a whole is retried item by item so a bad
//   item gets its own error and the others their results.
#pragma once

#include "autorig/v1/worker_service.pb.h"
#include "core/train/communicator.h"
#include "worker/model_cache.h"

#include <absl/status/status.h>

#include <optional>
#include <vector>

namespace autorig::worker {

// The results of items [share.begin, share.end) of the batch, in order (no MPI).
std::vector<v1::PredictItemResult> rig_share(const v1::PredictBatch& batch, std::size_t begin, std::size_t end,
                                             predict::Rigger* rigger, const absl::Status& missing_models);

class PredictRunner {
 public:
  PredictRunner(train::Communicator& comm, RiggerCache& cache) : comm_(comm), cache_(cache) {}

  // Collective: every rank loads the same blobs; if any rank fails, every rank drops them,
  // so the caches stay identical.  Returns this rank's status (rank 0: the first failure).
  absl::Status load_models(const ModelBlobs& blobs);
  // The same collective for a rank that could not even decode the blobs.
  absl::Status fail_load(const absl::Status& why);

  // Collective: every rank rigs its share; rank 0 gets the whole batch's results (the other
  // ranks nullopt).  compute_seconds is the wall time of the slowest share, at rank 0.
  std::optional<v1::CompletePredictRequest> run(const v1::PredictBatch& batch);

  bool has_models(const v1::PredictBatch& batch) { return cache_.find(rigger_key(batch)) != nullptr; }
  // Why the models are missing, for the items' errors (the last load failure).
  void set_missing_reason(absl::Status reason) { missing_reason_ = std::move(reason); }

 private:
  train::Communicator& comm_;
  RiggerCache& cache_;
  absl::Status missing_reason_ = absl::FailedPreconditionError("models of the batch are not loaded");
};

}  // namespace autorig::worker
