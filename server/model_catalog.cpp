#include "server/model_catalog.h"

#include "core/models/model.h"
#include "server/status_macros.h"

#include <absl/strings/str_cat.h>
#include "server/log_format.h"

#include <spdlog/spdlog.h>

#include <fstream>
#include <sstream>

namespace autorig::server {
namespace fs = std::filesystem;
namespace v1 = ::autorig::v1;
namespace {

const std::string kDefaultSkeleton = absl::StrCat("builtin:", models::kServedSkeletonModel);
const std::string kDefaultSkin = absl::StrCat("builtin:", models::kServedSkinModel);

absl::StatusOr<std::string> read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path.string()));
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

}  // namespace

ModelCatalog::ModelCatalog(JobStore& store, ArtifactFiles& files, IdGenerator& ids)
    : store_(store), files_(files), ids_(ids) {}

absl::Status ModelCatalog::load(const fs::path& models_dir) {
  for (const std::string& name : models::model_names()) {
    v1::ModelInfo info;
    info.set_id(absl::StrCat("builtin:", name));
    info.set_model(name);
    info.set_kind(models::model_kind(name) == models::ModelKind::kSkeleton ? "skeleton" : "skin");
    const fs::path checkpoint = models_dir.empty() ? fs::path() : models_dir / (name + ".ckpt");
    std::error_code ec;
    if (!checkpoint.empty() && fs::is_regular_file(checkpoint, ec)) {
      AR_ASSIGN_OR_RETURN(std::string bytes, read_file(checkpoint));
      const std::string sha = io::sha256_hex(bytes);
      const std::string file_name = name + ".ckpt";
      AR_ASSIGN_OR_RETURN(std::optional<v1::Artifact> existing, store_.find_artifact("checkpoint", file_name, sha));
      if (!existing) {
        v1::Artifact artifact;
        artifact.set_id(ids_.next("art"));
        artifact.set_kind("checkpoint");
        artifact.set_name(file_name);
        AR_ASSIGN_OR_RETURN(WrittenFile written, files_.write_all(artifact.id(), bytes));
        artifact.set_bytes(written.bytes);
        artifact.set_sha256(written.sha256);
        AR_RETURN_IF_ERROR(store_.add_artifact(artifact));
        existing = artifact;
        spdlog::info("event=builtin_checkpoint_imported model={} artifact={} bytes={} path={}", name, artifact.id(),
                     written.bytes, checkpoint.string());
      }
      info.set_artifact_id(existing->id());
    }
    AR_RETURN_IF_ERROR(store_.put_model(info));
  }
  AR_ASSIGN_OR_RETURN(auto ids, store_.serving());
  absl::StatusOr<ServingModels> serving = resolve(ids.first.empty() ? kDefaultSkeleton : ids.first,
                                                  ids.second.empty() ? kDefaultSkin : ids.second);
  if (!serving.ok()) {
    spdlog::warn("event=serving_model_reset error=\"{}\"", serving.status().message());
    serving = resolve(kDefaultSkeleton, kDefaultSkin);
  }
  if (!serving.ok()) return serving.status();
  std::lock_guard lock(mu_);
  serving_ = *serving;
  return absl::OkStatus();
}

absl::StatusOr<ServingModels> ModelCatalog::resolve(const std::string& skeleton_id,
                                                    const std::string& skin_id) const {
  ServingModels s;
  for (const auto& [id, kind, model_id, artifact_id] :
       {std::tuple{&skeleton_id, "skeleton", &s.skeleton_model_id, &s.skeleton_artifact_id},
        std::tuple{&skin_id, "skin", &s.skin_model_id, &s.skin_artifact_id}}) {
    AR_ASSIGN_OR_RETURN(std::optional<v1::ModelInfo> info, store_.model(*id));
    if (!info) return absl::NotFoundError(absl::StrCat("model '", *id, "' not found (see ListModels)"));
    if (info->kind() != kind)
      return absl::InvalidArgumentError(absl::StrCat("model '", *id, "' is a ", info->kind(), " model, not a ", kind,
                                                     " model"));
    *model_id = info->id();
    *artifact_id = info->artifact_id();
  }
  return s;
}

absl::StatusOr<std::vector<v1::ModelInfo>> ModelCatalog::list() {
  AR_ASSIGN_OR_RETURN(std::vector<v1::ModelInfo> models, store_.models());
  const ServingModels s = serving();
  for (v1::ModelInfo& m : models) m.set_serving(m.id() == s.skeleton_model_id || m.id() == s.skin_model_id);
  return models;
}

absl::StatusOr<v1::ModelVersion> ModelCatalog::set_serving(const std::string& skeleton_model_id,
                                                           const std::string& skin_model_id) {
  std::lock_guard lock(mu_);
  AR_ASSIGN_OR_RETURN(ServingModels next,
                      resolve(skeleton_model_id.empty() ? serving_.skeleton_model_id : skeleton_model_id,
                              skin_model_id.empty() ? serving_.skin_model_id : skin_model_id));
  AR_RETURN_IF_ERROR(store_.set_serving(next.skeleton_model_id, next.skin_model_id));
  serving_ = next;
  v1::ModelVersion version;
  version.set_skeleton_model_id(next.skeleton_model_id);
  version.set_skin_model_id(next.skin_model_id);
  return version;
}

absl::StatusOr<ServingModels> ModelCatalog::resolve_pair(const std::string& skeleton_model_id,
                                                         const std::string& skin_model_id) const {
  const ServingModels now = serving();
  return resolve(skeleton_model_id.empty() ? now.skeleton_model_id : skeleton_model_id,
                 skin_model_id.empty() ? now.skin_model_id : skin_model_id);
}

ServingModels ModelCatalog::serving() const {
  std::lock_guard lock(mu_);
  return serving_;
}

}  // namespace autorig::server
