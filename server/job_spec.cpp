#include "server/job_spec.h"

#include "core/io/bounded_json.h"
#include "proto/convert/predict_options.h"
#include "core/models/model.h"
#include "core/train/trainer.h"
#include "server/status_macros.h"

#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <nlohmann/json.hpp>

#include <algorithm>

namespace autorig::server {
namespace v1 = ::autorig::v1;
namespace {

absl::Status check_dataset(const std::string& dataset_id, const std::string& field, JobStore& store) {
  absl::StatusOr<v1::Artifact> artifact = store.artifact(dataset_id);
  if (!artifact.ok()) {
    if (artifact.status().code() == absl::StatusCode::kNotFound)
      return absl::InvalidArgumentError(absl::StrCat(field, ": no artifact '", dataset_id, "' (upload it with UploadDataset)"));
    return artifact.status();
  }
  if (artifact->kind() != "dataset")
    return absl::InvalidArgumentError(absl::StrCat(field, ": artifact '", dataset_id, "' is a ", artifact->kind(), ", not a dataset"));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<v1::JobSpec> validate_submit(const v1::SubmitJobRequest& request, JobStore& store,
                                            const ModelCatalog& catalog) {
  if (request.idempotency_key().empty()) return absl::InvalidArgumentError("idempotency_key is required");
  if (request.idempotency_key().size() > 128) return absl::InvalidArgumentError("idempotency_key is longer than 128 bytes");
  const v1::JobSpec& spec = request.spec();
  switch (spec.kind_case()) {
    case v1::JobSpec::kTrain: {
      const v1::TrainJobSpec& train = spec.train();
      const auto& names = models::model_names();
      if (std::find(names.begin(), names.end(), train.model()) == names.end())
        return absl::InvalidArgumentError(absl::StrCat("spec.train.model: unknown model '", train.model(),
                                                       "' (known: ", absl::StrJoin(names, ", "), ")"));
      if (!train.dataset_id().empty()) AR_RETURN_IF_ERROR(check_dataset(train.dataset_id(), "spec.train.dataset_id", store));
      if (!train.config_json().empty()) {
        absl::StatusOr<nlohmann::json> parsed_json = io::parse_bounded_json(train.config_json(), "spec.train.config_json");
        if (!parsed_json.ok()) return parsed_json.status();
        nlohmann::json& config = *parsed_json;
        if (!config.is_object()) return absl::InvalidArgumentError("spec.train.config_json: not a JSON object");
        if (absl::Status st = train::check_no_local_paths(config, "spec.train.config_json"); !st.ok()) return st;
        if (config.contains("data") && !config["data"].is_object())
          return absl::InvalidArgumentError("spec.train.config_json: data: expected an object");
        // The worker always sets data.paths to the job's dataset (worker/train_job.cpp), so
        // the config is checked with a stand-in path, not rejected for naming none.
        config["data"]["paths"] = nlohmann::json::array({"<dataset>"});
        absl::StatusOr<train::TrainConfig> parsed = train::parse_train_config(config);
        if (!parsed.ok())
          return absl::InvalidArgumentError(absl::StrCat("spec.train.config_json: ", parsed.status().message()));
      }
      if (train.epochs() > 100'000) return absl::InvalidArgumentError("spec.train.epochs: above 100000");
      if (train.batch_size() > 4096) return absl::InvalidArgumentError("spec.train.batch_size: above 4096");
      if (!(train.learning_rate() >= 0.0) || train.learning_rate() > 10.0)
        return absl::InvalidArgumentError("spec.train.learning_rate: must be in [0, 10] (0 = default)");
      return spec;
    }
    case v1::JobSpec::kBatchPredict: {
      const v1::BatchPredictJobSpec& batch = spec.batch_predict();
      if (batch.dataset_id().empty()) return absl::InvalidArgumentError("spec.batch_predict.dataset_id is required");
      AR_RETURN_IF_ERROR(check_dataset(batch.dataset_id(), "spec.batch_predict.dataset_id", store));
      const v1::PredictOptions& options = batch.options();
      AR_RETURN_IF_ERROR(convert::check_predict_options(options, "spec.batch_predict.options"));
      absl::StatusOr<ServingModels> models = catalog.resolve_pair(batch.skeleton_model_id(), batch.skin_model_id());
      if (!models.ok())
        return absl::Status(models.status().code(), absl::StrCat("spec.batch_predict: ", models.status().message()));
      v1::JobSpec pinned = spec;
      pinned.mutable_batch_predict()->set_skeleton_model_id(models->skeleton_model_id);
      pinned.mutable_batch_predict()->set_skin_model_id(models->skin_model_id);
      return pinned;
    }
    default:
      return absl::InvalidArgumentError("spec: neither train nor batch_predict is set");
  }
}

}  // namespace autorig::server
