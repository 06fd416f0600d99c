// The serving models of a pool: resolved once on rank 0, built on every rank.
//
// Rank 0 turns a batch's (model id, artifact id) pairs into ModelBlobs with a ModelResolver:
//   artifact id set             → the checkpoint fetched once with an ArtifactFetcher
//                                 (FetchArtifact, sha256 checked, cached on disk)
//   "builtin:<registry name>"   → <models dir>/<name>.ckpt when present, else an untrained
//                                 model of that name with kUntrainedSeed (logged as a warning)
//   both empty                  → no model (a skeleton-less pool needs the caller's joints)
// and broadcasts them (Command kLoadModels).  Every rank then builds the same Rigger from
// the same bytes into its RiggerCache; the caches stay identical because every rank sees
// the same commands in the same order (LRU eviction included).
#pragma once

#include "core/nn/thread_pool.h"
#include "core/predict/rigger.h"

#include <absl/status/statusor.h>

#include <cstdint>
#include <list>
#include <memory>
#include <string>
#include <utility>

namespace autorig::v1 {
class PredictBatch;
}

namespace autorig::worker {

inline constexpr std::uint64_t kUntrainedSeed = 20251212;

struct ModelBlob {
  std::string key;         // what identifies the model: artifact id or model id; "" = none
  std::string checkpoint;  // checkpoint file bytes, or empty for…
  std::string untrained;   // …an untrained model of this registry name (empty: no model)
  bool present() const { return !checkpoint.empty() || !untrained.empty(); }
};

struct ModelBlobs {
  ModelBlob skeleton, skin;
};

std::string encode_model_blobs(const ModelBlobs& blobs);
absl::StatusOr<ModelBlobs> decode_model_blobs(std::string_view bytes);

// The cache key of a batch's model pair (the same on every rank).
std::string rigger_key(const v1::PredictBatch& batch);
std::string rigger_key(const ModelBlobs& blobs);

// Fetches an artifact into a local file, once; returns its path.
class ArtifactFetcher {
 public:
  virtual ~ArtifactFetcher() = default;
  virtual absl::StatusOr<std::string> fetch(const std::string& artifact_id) = 0;
};

class ModelResolver {
 public:
  ModelResolver(ArtifactFetcher* fetcher, std::string models_dir)
      : fetcher_(fetcher), models_dir_(std::move(models_dir)) {}
  // kind: "skeleton" or "skin" (checked against the registry for builtin names).
  absl::StatusOr<ModelBlob> resolve(const std::string& model_id, const std::string& artifact_id,
                                    const std::string& kind);
  absl::StatusOr<ModelBlobs> resolve(const v1::PredictBatch& batch);

 private:
  ArtifactFetcher* fetcher_;
  std::string models_dir_;
};

// Riggers built from ModelBlobs, most recently used first, at most `capacity` of them.
class RiggerCache {
 public:
  RiggerCache(nn::ThreadPool* pool, std::string scratch_dir, std::size_t capacity = 2,
              predict::RiggerOptions options = {})
      : pool_(pool), scratch_dir_(std::move(scratch_dir)), capacity_(std::max<std::size_t>(capacity, 1)),
        options_(options) {}

  predict::Rigger* find(const std::string& key);  // null when absent; marks it used
  // Builds the Rigger of the blobs under rigger_key(blobs), evicting the least recently used.
  absl::Status load(const ModelBlobs& blobs);
  void evict(const std::string& key);
  std::size_t size() const { return entries_.size(); }

 private:
  nn::ThreadPool* pool_;
  std::string scratch_dir_;
  std::size_t capacity_;
  predict::RiggerOptions options_;
  std::list<std::pair<std::string, std::unique_ptr<predict::Rigger>>> entries_;
};

}  // namespace autorig::worker
