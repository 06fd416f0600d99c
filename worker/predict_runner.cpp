#include "worker/status_text.h"
#include "worker/predict_runner.h"

#include "worker/batch_shares.h"
#include "worker/predict_response.h"

#include <absl/strings/str_cat.h>
#include <spdlog/spdlog.h>

#include <chrono>

namespace autorig::worker {
namespace {

using Clock = std::chrono::steady_clock;

v1::ModelVersion model_version(const v1::PredictBatch& batch) {
  v1::ModelVersion m;
  m.set_skeleton_model_id(batch.skeleton_model_id());
  m.set_skin_model_id(batch.skin_model_id());
  return m;
}

// Rigs `indices` of the batch in one call; on success fills `out` (parallel to indices).
absl::Status rig_together(const v1::PredictBatch& batch, const std::vector<std::size_t>& indices,
                          const std::vector<ItemMesh>& meshes, predict::Rigger& rigger,
                          std::vector<v1::PredictItemResult>& out) {
  std::vector<predict::RigRequest> requests(indices.size());
  for (std::size_t i = 0; i < indices.size(); ++i) {
    requests[i].vertices = &meshes[i].vertices;
    requests[i].faces = &meshes[i].faces;
    requests[i].joints = meshes[i].joints;
    requests[i].seed = batch.items(static_cast<int>(indices[i])).options().seed();
  }
  absl::StatusOr<std::vector<predict::RigResult>> rigged = rigger.rig(requests);
  if (!rigged.ok()) return rigged.status();
  ResponseContext context;
  context.model = model_version(batch);
  context.batch_size = static_cast<std::uint32_t>(batch.items_size());
  context.share_size = indices.size();
  out.clear();
  for (std::size_t i = 0; i < indices.size(); ++i) {
    const v1::PredictItem& item = batch.items(static_cast<int>(indices[i]));
    absl::StatusOr<v1::PredictResponse> response = build_response(item, meshes[i], (*rigged)[i], context);
    v1::PredictItemResult r = response.ok() ? v1::PredictItemResult() : error_result(item.request_id(), response.status());
    if (response.ok()) {
      r.set_request_id(item.request_id());
      *r.mutable_response() = std::move(*response);
    }
    out.push_back(std::move(r));
  }
  return absl::OkStatus();
}

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

std::vector<v1::PredictItemResult> rig_share(const v1::PredictBatch& batch, std::size_t begin, std::size_t end,
                                             predict::Rigger* rigger, const absl::Status& missing_models) {
  std::vector<v1::PredictItemResult> results(end - begin);
  std::vector<std::size_t> valid;  // batch indices
  std::vector<ItemMesh> meshes;
  for (std::size_t i = begin; i < end; ++i) {
    const v1::PredictItem& item = batch.items(static_cast<int>(i));
    if (rigger == nullptr) {
      results[i - begin] = error_result(item.request_id(), missing_models);
      continue;
    }
    absl::StatusOr<ItemMesh> mesh = item_mesh(item);
    absl::Status status = mesh.ok() ? check_options(item.options()) : mesh.status();
    if (!status.ok()) {
      results[i - begin] = error_result(item.request_id(), status);
      continue;
    }
    valid.push_back(i);
    meshes.push_back(std::move(*mesh));
  }
  if (valid.empty()) return results;

  std::vector<v1::PredictItemResult> rigged;
  if (rig_together(batch, valid, meshes, *rigger, rigged).ok()) {
    for (std::size_t i = 0; i < valid.size(); ++i) results[valid[i] - begin] = std::move(rigged[i]);
    return results;
  }
  // One item spoiled the share: each on its own, for per-item errors.
  for (std::size_t i = 0; i < valid.size(); ++i) {
    const std::vector<std::size_t> one = {valid[i]};
    std::vector<ItemMesh> one_mesh;
    one_mesh.push_back(std::move(meshes[i]));
    std::vector<v1::PredictItemResult> single;
    absl::Status s = rig_together(batch, one, one_mesh, *rigger, single);
    const std::string& id = batch.items(static_cast<int>(valid[i])).request_id();
    results[valid[i] - begin] = s.ok() ? std::move(single[0]) : error_result(id, s);
  }
  return results;
}

absl::Status PredictRunner::load_models(const ModelBlobs& blobs) {
  absl::Status status = cache_.load(blobs);
  std::vector<double> failures = {status.ok() ? 0.0 : 1.0};
  comm_.allreduce_sum(failures);
  if (failures[0] > 0) {
    // Some rank could not build them: nobody keeps them.
    const std::string key = rigger_key(blobs);
    if (status.ok()) {
      status = absl::InternalError(absl::StrCat("models ", key, " failed to load on ", failures[0], " rank(s)"));
      cache_.evict(key);
    }
    missing_reason_ = status;
    spdlog::warn("event=models_load_failed rank={} key=\"{}\" error=\"{}\"", comm_.rank(), key, status_text(status));
  }
  return status;
}

absl::Status PredictRunner::fail_load(const absl::Status& why) {
  std::vector<double> failures = {1.0};
  comm_.allreduce_sum(failures);
  missing_reason_ = why;
  return why;
}

std::optional<v1::CompletePredictRequest> PredictRunner::run(const v1::PredictBatch& batch) {
  const auto t0 = Clock::now();
  const Share share = share_of(static_cast<std::size_t>(batch.items_size()), comm_.size(), comm_.rank());
  predict::Rigger* rigger = cache_.find(rigger_key(batch));
  v1::CompletePredictRequest mine;
  for (v1::PredictItemResult& r : rig_share(batch, share.begin, share.end, rigger, missing_reason_))
    *mine.add_results() = std::move(r);
  mine.set_compute_seconds(seconds_since(t0));
  spdlog::info("event=share_rigged rank={} batch={} items={} first={} seconds={:.4f}", comm_.rank(),
               batch.batch_id(), share.size(), share.begin, mine.compute_seconds());

  std::vector<std::string> shares = comm_.gather(mine.SerializeAsString(), 0);
  if (comm_.rank() != 0) return std::nullopt;
  v1::CompletePredictRequest all;
  all.set_batch_id(batch.batch_id());
  double slowest = 0;
  for (std::size_t r = 0; r < shares.size(); ++r) {
    v1::CompletePredictRequest part;
    const Share expected = share_of(static_cast<std::size_t>(batch.items_size()), comm_.size(), static_cast<int>(r));
    if (!part.ParseFromString(shares[r]) || static_cast<std::size_t>(part.results_size()) != expected.size()) {
      // Cannot happen between ranks of one build; answered per item rather than dropped.
      for (std::size_t i = expected.begin; i < expected.end; ++i)
        *all.add_results() = error_result(batch.items(static_cast<int>(i)).request_id(),
                                          absl::InternalError(absl::StrCat("rank ", r, " sent an unreadable share")));
      continue;
    }
    slowest = std::max(slowest, part.compute_seconds());
    for (v1::PredictItemResult& result : *part.mutable_results()) *all.add_results() = std::move(result);
  }
  all.set_compute_seconds(std::max(slowest, seconds_since(t0)));
  return all;
}

}  // namespace autorig::worker
