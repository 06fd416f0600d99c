// The models Predict can serve and the pair it serves now.
//
// Builtins: "builtin:<registry name>" for every model of core/models (ptcnn-skeleton,
// ptcnn-skin, …).  When <models dir>/<name>.ckpt exists at startup the builtin refers to it:
// the file is copied into the artifact store once (deduplicated by name + sha256) and the
// model's artifact_id names it, so workers fetch the weights with FetchArtifact; otherwise
// artifact_id is empty and workers use the registry's initialization.  Trained models
// ("<job id>:<model>") are added by JobStore::finish.  The serving pair is persisted (default
// builtin:<models::kServedSkeletonModel> + builtin:<models::kServedSkinModel>).
#pragma once

#include "server/artifact_files.h"
#include "server/ids.h"
#include "server/job_store.h"

#include <absl/status/statusor.h>

#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

namespace autorig::server {

struct ServingModels {
  std::string skeleton_model_id, skeleton_artifact_id;
  std::string skin_model_id, skin_artifact_id;
};

class ModelCatalog {
 public:
  ModelCatalog(JobStore& store, ArtifactFiles& files, IdGenerator& ids);

  // Registers the builtins (models_dir may be empty or missing) and loads the serving pair.
  absl::Status load(const std::filesystem::path& models_dir);

  absl::StatusOr<std::vector<autorig::v1::ModelInfo>> list();
  // Either id may be empty (keep the current one); NotFound for an unknown id,
  // InvalidArgument for a model of the wrong kind.
  absl::StatusOr<autorig::v1::ModelVersion> set_serving(const std::string& skeleton_model_id,
                                                        const std::string& skin_model_id);
  ServingModels serving() const;
  // The models and artifacts of a (skeleton, skin) pair; either id may be empty (= the one
  // serving now).  NotFound for an unknown id, InvalidArgument for a model of the wrong kind.
  absl::StatusOr<ServingModels> resolve_pair(const std::string& skeleton_model_id,
                                             const std::string& skin_model_id) const;

 private:
  absl::StatusOr<ServingModels> resolve(const std::string& skeleton_id, const std::string& skin_id) const;

  JobStore& store_;
  ArtifactFiles& files_;
  IdGenerator& ids_;
  mutable std::mutex mu_;
  ServingModels serving_;
};

}  // namespace autorig::server
