#include "core/predict/rigger.h"

#include "core/mesh/normalize.h"
#include "core/mesh/sampler.h"
#include "core/nn/checkpoint.h"
#include "core/nn/rng.h"
#include "core/predict/mirror_average.h"

#include <absl/strings/str_cat.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <stdexcept>

namespace autorig::predict {
namespace {

using Clock = std::chrono::steady_clock;
using nn::Index;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

absl::Status check_request(const RigRequest& r, std::size_t i, bool have_skeleton) {
  const auto bad = [i](auto&&... parts) {
    return absl::InvalidArgumentError(absl::StrCat("request ", i, ": ", parts...));
  };
  if (r.vertices == nullptr || r.vertices->cols() == 0) return bad("no vertices");
  if (!r.vertices->allFinite()) return bad("a vertex coordinate is NaN or infinite");
  if (r.faces != nullptr && r.faces->size() > 0) {
    const auto lo = r.faces->minCoeff(), hi = r.faces->maxCoeff();
    if (lo < 0 || hi >= r.vertices->cols())
      return bad("face index ", lo < 0 ? lo : hi, " out of range [0, ", r.vertices->cols(), ")");
  }
  if (r.joints && !r.joints->allFinite()) return bad("a joint coordinate is NaN or infinite");
  if (!r.joints && !have_skeleton) return bad("no joints given and no skeleton model loaded");
  return absl::OkStatus();
}

template <class M>
absl::StatusOr<std::unique_ptr<M>> load_model(const std::string& path, bool skeleton) {
  auto data = nn::load_checkpoint(path);
  if (!data.ok()) return data.status();
  models::ModelConfig config;
  try {
    from_json(data->model_config, config);
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": bad model config: ", e.what()));
  }
  std::unique_ptr<M> model;
  try {
    const bool is_skeleton = models::model_kind(config.model) == models::ModelKind::kSkeleton;
    if (is_skeleton != skeleton)
      return absl::InvalidArgumentError(absl::StrCat(path, ": ", config.model, " is not a ",
                                                     skeleton ? "skeleton" : "skin", " model"));
    if constexpr (std::is_same_v<M, models::SkeletonModel<float>>)
      model = models::make_skeleton_model<float>(config);
    else
      model = models::make_skin_model<float>(config);
  } catch (const std::invalid_argument& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", e.what()));
  }
  if (auto status = nn::restore_into(*data, model->params()); !status.ok()) return status;
  return model;
}

}  // namespace

Rigger::Rigger(std::unique_ptr<models::SkeletonModel<float>> skeleton,
               std::unique_ptr<models::SkinModel<float>> skin, nn::ThreadPool* pool,
               RiggerOptions options)
    : skeleton_(std::move(skeleton)), skin_(std::move(skin)), pool_(pool), options_(options) {
  if (skeleton_) skeleton_->params().set_pool(pool_);
  if (skin_) skin_->params().set_pool(pool_);
  if (options_.mirror_average && skeleton_)
    mirrored_skeleton_ = std::make_unique<MirrorAveragedSkeleton<float>>(*skeleton_);
  if (options_.mirror_average && skin_) mirrored_skin_ = std::make_unique<MirrorAveragedSkin<float>>(*skin_);
}

absl::StatusOr<std::unique_ptr<Rigger>> Rigger::from_checkpoints(
    const std::string& skeleton_checkpoint, const std::string& skin_checkpoint,
    nn::ThreadPool* pool, RiggerOptions options) {
  std::unique_ptr<models::SkeletonModel<float>> skeleton;
  std::unique_ptr<models::SkinModel<float>> skin;
  if (!skeleton_checkpoint.empty()) {
    auto loaded = load_model<models::SkeletonModel<float>>(skeleton_checkpoint, true);
    if (!loaded.ok()) return loaded.status();
    skeleton = std::move(*loaded);
  }
  if (!skin_checkpoint.empty()) {
    auto loaded = load_model<models::SkinModel<float>>(skin_checkpoint, false);
    if (!loaded.ok()) return loaded.status();
    skin = std::move(*loaded);
  }
  return std::make_unique<Rigger>(std::move(skeleton), std::move(skin), pool, options);
}

absl::StatusOr<std::vector<RigResult>> Rigger::rig(std::span<const RigRequest> requests) {
  const auto B = static_cast<Index>(requests.size());
  const Index N = options_.num_points, J = rig::kNumJoints;
  std::vector<RigResult> results(requests.size());
  if (B == 0) return results;

  // Per request: the normalization, the normalized vertices and the sampled cloud.
  std::vector<mesh::Normalization> frames(requests.size());
  std::vector<mesh::Matrix3Xf> normalized(requests.size());
  nn::Mat<float> points(3, B * N);  // 3 × (B·N)
  bool need_skeleton = false;
  for (std::size_t i = 0; i < requests.size(); ++i) {
    const RigRequest& r = requests[i];
    if (auto status = check_request(r, i, skeleton_ != nullptr); !status.ok()) return status;
    need_skeleton |= !r.joints.has_value();
    const auto t0 = Clock::now();
    try {
      frames[i] = mesh::fit_normalization(*r.vertices);
      normalized[i] = frames[i].apply(*r.vertices);
      const mesh::Matrix3Xi no_faces(3, 0);
      const mesh::Matrix3Xi& faces = r.faces ? *r.faces : no_faces;
      mesh::SamplerOptions sampling;
      sampling.num_samples = N;
      // Without faces every point must be a vertex.
      sampling.vertex_samples = faces.cols() == 0 ? N : std::min(options_.vertex_samples, N);
      if (faces.cols() == 0 && r.vertices->cols() < N)
        return absl::InvalidArgumentError(absl::StrCat("request ", i, ": ", r.vertices->cols(),
                                                       " vertices and no faces; need at least ", N));
      nn::Rng rng(r.seed);
      const mesh::SampledCloud cloud = mesh::sample_mixed(normalized[i], faces, nullptr, sampling, rng);
      points.middleCols(static_cast<Index>(i) * N, N) = cloud.points;
    } catch (const std::invalid_argument& e) {
      return absl::InvalidArgumentError(absl::StrCat("request ", i, ": ", e.what()));
    }
    results[i].timings.prepare_seconds = seconds_since(t0);
  }

  // Joints 3 × (B·J), normalized: predicted, or the caller's.
  const auto t_network = Clock::now();
  nn::Mat<float> joints(3, B * J);
  models::SkeletonModel<float>* skeleton = mirrored_skeleton_ ? mirrored_skeleton_.get() : skeleton_.get();
  models::SkinModel<float>* skin = mirrored_skin_ ? mirrored_skin_.get() : skin_.get();
  if (need_skeleton) joints = skeleton->forward(points, B, nn::Mode::kInfer);
  for (std::size_t i = 0; i < requests.size(); ++i)
    if (requests[i].joints)
      joints.middleCols(static_cast<Index>(i) * J, J) = frames[i].apply(*requests[i].joints);
  const nn::Mat<float>* point_skin = nullptr;  // J × (B·N)
  if (skin) point_skin = &skin->forward(points, joints, B, nn::Mode::kInfer);
  const double network_seconds = seconds_since(t_network);

  for (std::size_t i = 0; i < requests.size(); ++i) {
    RigResult& result = results[i];
    result.timings.network_seconds = network_seconds;
    const auto b = static_cast<Index>(i);
    result.rig.joints = requests[i].joints ? *requests[i].joints
                                           : JointMatrix(frames[i].invert(joints.middleCols(b * J, J)));
    if (point_skin == nullptr) continue;
    const auto t0 = Clock::now();
    const mesh::Matrix3Xf cloud = points.middleCols(b * N, N);
    const mesh::MatrixXf cloud_skin = point_skin->middleCols(b * N, N);
    result.rig.skin = mesh::transfer_skin(cloud, cloud_skin, normalized[i], options_.transfer);
    result.timings.transfer_seconds = seconds_since(t0);
  }
  return results;
}

}  // namespace autorig::predict
