#include "worker/model_cache.h"

#include "autorig/v1/worker_service.pb.h"
#include "core/models/model.h"
#include "core/nn/checkpoint.h"
#include "worker/command.h"

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace autorig::worker {
namespace fs = std::filesystem;
namespace {

constexpr absl::string_view kBuiltinPrefix = "builtin:";

absl::StatusOr<std::string> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (!in.good() && !in.eof()) return absl::InternalError(absl::StrCat("error reading ", path));
  return bytes.str();
}

std::string blob_key(const std::string& model_id, const std::string& artifact_id) {
  return artifact_id.empty() ? model_id : absl::StrCat("artifact:", artifact_id);
}

// The model of a blob.  Checkpoints go through a scratch file (load_checkpoint reads files).
template <class M>
absl::StatusOr<std::unique_ptr<M>> build_model(const ModelBlob& blob, const std::string& scratch_dir,
                                               bool skeleton) {
  if (!blob.present()) return std::unique_ptr<M>();
  models::ModelConfig config;
  std::optional<nn::CheckpointData> data;
  if (!blob.checkpoint.empty()) {
    std::error_code ec;
    fs::create_directories(scratch_dir, ec);
    const std::string path =
        (fs::path(scratch_dir) / absl::StrCat("load-", ::getpid(), skeleton ? "-skeleton" : "-skin", ".ckpt")).string();
    {
      std::ofstream out(path, std::ios::binary | std::ios::trunc);
      out.write(blob.checkpoint.data(), static_cast<std::streamsize>(blob.checkpoint.size()));
      if (!out) return absl::InternalError(absl::StrCat("cannot write ", path));
    }
    absl::StatusOr<nn::CheckpointData> loaded = nn::load_checkpoint(path);
    fs::remove(path, ec);
    if (!loaded.ok())
      return absl::Status(loaded.status().code(), absl::StrCat(blob.key, ": ", loaded.status().message()));
    data = std::move(*loaded);
    try {
      from_json(data->model_config, config);
    } catch (const std::exception& e) {
      return absl::InvalidArgumentError(absl::StrCat(blob.key, ": bad model config: ", e.what()));
    }
  } else {
    config.model = blob.untrained;
    config.seed = kUntrainedSeed;
  }
  std::unique_ptr<M> model;
  try {
    if ((models::model_kind(config.model) == models::ModelKind::kSkeleton) != skeleton)
      return absl::InvalidArgumentError(
          absl::StrCat(blob.key, ": ", config.model, " is not a ", skeleton ? "skeleton" : "skin", " model"));
    if constexpr (std::is_same_v<M, models::SkeletonModel<float>>)
      model = models::make_skeleton_model<float>(config);
    else
      model = models::make_skin_model<float>(config);
  } catch (const std::invalid_argument& e) {
    return absl::InvalidArgumentError(absl::StrCat(blob.key, ": ", e.what()));
  }
  if (data) {
    if (absl::Status s = nn::restore_into(*data, model->params()); !s.ok())
      return absl::Status(s.code(), absl::StrCat(blob.key, ": ", s.message()));
  }
  return model;
}

void put_blob(std::string& out, const ModelBlob& blob) {
  put_bytes(out, blob.key);
  put_bytes(out, blob.checkpoint);
  put_bytes(out, blob.untrained);
}

absl::Status get_blob(std::string_view in, std::size_t* at, ModelBlob* blob) {
  for (std::string* field : {&blob->key, &blob->checkpoint, &blob->untrained}) {
    absl::StatusOr<std::string_view> part = get_bytes(in, at);
    if (!part.ok()) return part.status();
    field->assign(part->data(), part->size());
  }
  return absl::OkStatus();
}

}  // namespace

std::string encode_model_blobs(const ModelBlobs& blobs) {
  std::string out;
  put_blob(out, blobs.skeleton);
  put_blob(out, blobs.skin);
  return out;
}

absl::StatusOr<ModelBlobs> decode_model_blobs(std::string_view bytes) {
  ModelBlobs blobs;
  std::size_t at = 0;
  if (absl::Status s = get_blob(bytes, &at, &blobs.skeleton); !s.ok()) return s;
  if (absl::Status s = get_blob(bytes, &at, &blobs.skin); !s.ok()) return s;
  if (at != bytes.size()) return absl::InvalidArgumentError("trailing bytes after the model blobs");
  return blobs;
}

std::string rigger_key(const v1::PredictBatch& batch) {
  return absl::StrCat("skeleton=", blob_key(batch.skeleton_model_id(), batch.skeleton_artifact_id()),
                      " skin=", blob_key(batch.skin_model_id(), batch.skin_artifact_id()));
}

std::string rigger_key(const ModelBlobs& blobs) {
  return absl::StrCat("skeleton=", blobs.skeleton.key, " skin=", blobs.skin.key);
}

absl::StatusOr<ModelBlob> ModelResolver::resolve(const std::string& model_id, const std::string& artifact_id,
                                                 const std::string& kind) {
  ModelBlob blob;
  blob.key = blob_key(model_id, artifact_id);
  if (!artifact_id.empty()) {
    if (fetcher_ == nullptr) return absl::FailedPreconditionError("no artifact fetcher");
    absl::StatusOr<std::string> path = fetcher_->fetch(artifact_id);
    if (!path.ok()) return path.status();
    absl::StatusOr<std::string> bytes = read_file(*path);
    if (!bytes.ok()) return bytes.status();
    blob.checkpoint = std::move(*bytes);
    return blob;
  }
  if (model_id.empty()) return blob;
  if (!absl::StartsWith(model_id, kBuiltinPrefix))
    return absl::InvalidArgumentError(
        absl::StrCat(kind, " model '", model_id, "' has no artifact id and is not builtin:<name>"));
  const std::string name = model_id.substr(kBuiltinPrefix.size());
  const auto& names = models::model_names();
  if (std::find(names.begin(), names.end(), name) == names.end())
    return absl::NotFoundError(absl::StrCat("unknown builtin model '", name, "'"));
  const bool is_skeleton = models::model_kind(name) == models::ModelKind::kSkeleton;
  if (is_skeleton != (kind == "skeleton"))
    return absl::InvalidArgumentError(absl::StrCat("builtin model '", name, "' is not a ", kind, " model"));
  if (!models_dir_.empty()) {
    const fs::path file = fs::path(models_dir_) / (name + ".ckpt");
    std::error_code ec;
    if (fs::is_regular_file(file, ec)) {
      absl::StatusOr<std::string> bytes = read_file(file.string());
      if (!bytes.ok()) return bytes.status();
      blob.checkpoint = std::move(*bytes);
      spdlog::info("event=builtin_model model={} checkpoint={}", name, file.string());
      return blob;
    }
  }
  spdlog::warn("event=builtin_model_untrained model={} seed={} models_dir={} "
               "note=\"no checkpoint; predictions come from an untrained network\"",
               name, kUntrainedSeed, models_dir_);
  blob.untrained = name;
  return blob;
}

absl::StatusOr<ModelBlobs> ModelResolver::resolve(const v1::PredictBatch& batch) {
  ModelBlobs blobs;
  absl::StatusOr<ModelBlob> skeleton =
      resolve(batch.skeleton_model_id(), batch.skeleton_artifact_id(), "skeleton");
  if (!skeleton.ok()) return skeleton.status();
  absl::StatusOr<ModelBlob> skin = resolve(batch.skin_model_id(), batch.skin_artifact_id(), "skin");
  if (!skin.ok()) return skin.status();
  blobs.skeleton = std::move(*skeleton);
  blobs.skin = std::move(*skin);
  return blobs;
}

predict::Rigger* RiggerCache::find(const std::string& key) {
  auto it = std::find_if(entries_.begin(), entries_.end(), [&](const auto& e) { return e.first == key; });
  if (it == entries_.end()) return nullptr;
  entries_.splice(entries_.begin(), entries_, it);
  return entries_.front().second.get();
}

absl::Status RiggerCache::load(const ModelBlobs& blobs) {
  const std::string key = rigger_key(blobs);
  if (find(key) != nullptr) return absl::OkStatus();
  auto skeleton = build_model<models::SkeletonModel<float>>(blobs.skeleton, scratch_dir_, true);
  if (!skeleton.ok()) return skeleton.status();
  auto skin = build_model<models::SkinModel<float>>(blobs.skin, scratch_dir_, false);
  if (!skin.ok()) return skin.status();
  // Evict first: the old models' memory is released before the new Rigger is kept.
  while (entries_.size() >= capacity_) entries_.pop_back();
  entries_.emplace_front(key, std::make_unique<predict::Rigger>(std::move(*skeleton), std::move(*skin), pool_, options_));
  return absl::OkStatus();
}

void RiggerCache::evict(const std::string& key) {
  entries_.remove_if([&](const auto& e) { return e.first == key; });
}

}  // namespace autorig::worker
