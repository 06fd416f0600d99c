#include "core/predict/rigger.h"

#include "core/mesh/normalize.h"
#include "core/mesh/sampler.h"
#include "core/nn/checkpoint.h"
#include "core/nn/rng.h"
#include "core/predict/rig_input.h"

#include <absl/strings/str_cat.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <stdexcept>

namespace autorig::predict {
namespace {

using Clock = std::chrono::steady_clock;
using nn::Index;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The request's mesh normalization, or InvalidArgument "request i: …".
absl::StatusOr<mesh::Normalization> check_request(const RigRequest& r, std::size_t i, bool have_skeleton,
                                                  const RigInputLimits& limits) {
  const auto bad = [i](auto&&... parts) {
    return absl::InvalidArgumentError(absl::StrCat("request ", i, ": ", parts...));
  };
  if (r.vertices == nullptr || r.vertices->cols() == 0) return bad("the mesh has no vertices");
  const mesh::Matrix3Xi no_faces(3, 0);
  absl::StatusOr<mesh::Normalization> frame = check_rig_input(*r.vertices, r.faces ? *r.faces : no_faces, limits);
  if (!frame.ok()) return bad(frame.status().message());
  if (r.joints && !r.joints->allFinite()) return bad("a joint coordinate is NaN or infinite");
  if (!r.joints && !have_skeleton) return bad("no joints given and no skeleton model loaded");
  return frame;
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
  run_ = TestTimeModels(skeleton_.get(), skin_.get(), {options_.mirror_average, options_.clouds});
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
  // N points a cloud, K clouds a mesh: the networks see N·K columns a mesh.
  const Index N = options_.num_points, K = options_.clouds, NK = N * K, J = rig::kNumJoints;
  std::vector<RigResult> results(requests.size());
  if (B == 0) return results;

  // Per request: the normalization, the normalized vertices and the sampled cloud.
  std::vector<mesh::Normalization> frames(requests.size());
  std::vector<mesh::Matrix3Xf> normalized(requests.size());
  nn::Mat<float> points(3, B * NK);  // 3 × (B·K·N)
  bool need_skeleton = false;
  const RigInputLimits input_limits{.sample_points = N, .vertex_samples = options_.vertex_samples};
  for (std::size_t i = 0; i < requests.size(); ++i) {
    const RigRequest& r = requests[i];
    absl::StatusOr<mesh::Normalization> frame = check_request(r, i, skeleton_ != nullptr, input_limits);
    if (!frame.ok()) return frame.status();
    need_skeleton |= !r.joints.has_value();
    const auto t0 = Clock::now();
    try {
      frames[i] = *frame;
      normalized[i] = frames[i].apply(*r.vertices);
      const mesh::Matrix3Xi no_faces(3, 0);
      const mesh::Matrix3Xi& faces = r.faces ? *r.faces : no_faces;
      mesh::SamplerOptions sampling;
      sampling.num_samples = N;
      // Without faces every point must be a vertex.
      sampling.vertex_samples = faces.cols() == 0 ? N : std::min(options_.vertex_samples, N);
      nn::Rng rng(r.seed);
      for (Index k = 0; k < K; ++k)
        points.middleCols(static_cast<Index>(i) * NK + k * N, N) =
            mesh::sample_mixed(normalized[i], faces, nullptr, sampling, rng).points;
    } catch (const std::invalid_argument& e) {
      return absl::InvalidArgumentError(absl::StrCat("request ", i, ": ", e.what()));
    }
    results[i].timings.prepare_seconds = seconds_since(t0);
  }

  // Joints 3 × (B·J), normalized: predicted, or the caller's; skin at the points J × (B·K·N).
  // The networks run on G meshes at a time, so that a forward holds at most
  // max_clouds_per_forward clouds (the mirror's doubled).
  const auto t_network = Clock::now();
  nn::Mat<float> joints(3, B * J);
  models::SkeletonModel<float>* const run_skeleton = run_.skeleton();
  models::SkinModel<float>* const run_skin = run_.skin();
  nn::Mat<float> point_skin(run_skin ? J : 0, B * NK);
  const Index clouds_per_mesh = K * (options_.mirror_average ? 2 : 1);
  const Index G = std::max<Index>(1, options_.max_clouds_per_forward / clouds_per_mesh);
  nn::Mat<float> group_copy;  // a group's points, when the batch takes several forwards
  for (Index b0 = 0; b0 < B; b0 += G) {
    const Index g = std::min(G, B - b0);
    const nn::Mat<float>& group = g == B ? points : (group_copy = points.middleCols(b0 * NK, g * NK));
    if (need_skeleton) joints.middleCols(b0 * J, g * J) = run_skeleton->forward(group, g, nn::Mode::kInfer);
    for (Index b = b0; b < b0 + g; ++b) {
      const RigRequest& r = requests[static_cast<std::size_t>(b)];
      if (r.joints) {
        joints.middleCols(b * J, J) = frames[static_cast<std::size_t>(b)].apply(*r.joints);
      } else if (!options_.section_centring.joints.empty() && r.faces && r.faces->cols() > 0) {
        centre_joints_in_sections(normalized[static_cast<std::size_t>(b)], *r.faces, joints.middleCols(b * J, J),
                                  options_.section_centring);
      }
    }
    if (run_skin)
      point_skin.middleCols(b0 * NK, g * NK) =
          run_skin->forward(group, joints.middleCols(b0 * J, g * J), g, nn::Mode::kInfer);
  }
  const double network_seconds = seconds_since(t_network);

  for (std::size_t i = 0; i < requests.size(); ++i) {
    RigResult& result = results[i];
    result.timings.network_seconds = network_seconds;
    const auto b = static_cast<Index>(i);
    result.rig.joints = requests[i].joints ? *requests[i].joints
                                           : JointMatrix(frames[i].invert(joints.middleCols(b * J, J)));
    if (!run_skin) continue;
    const auto t0 = Clock::now();
    const mesh::Matrix3Xf cloud = points.middleCols(b * NK, NK);
    const mesh::MatrixXf cloud_skin = point_skin.middleCols(b * NK, NK);
    result.rig.skin = mesh::transfer_skin(cloud, cloud_skin, normalized[i], options_.transfer);
    result.timings.transfer_seconds = seconds_since(t0);
  }
  return results;
}

}  // namespace autorig::predict
