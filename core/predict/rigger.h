// Mesh in, 22-joint rig out: the prediction path shared by rigctl, the worker and the
// trainer's validation.
//
// For each mesh: normalize to the competition's [−1, 1] cube (core/mesh/normalize.h),
// sample `num_points` points with the mixed sampler (seeded per request; `clouds` such
// clouds with RiggerOptions::clouds), predict the
// joints of the whole batch in one forward of the skeleton model (unless the caller gave
// joints), predict skin at the sampled points with the skin model, transfer it to every
// vertex (k-nearest inverse distance), and map joints back to the mesh's units.
//
//   request.vertices 3 × V, faces 3 × F (the caller's units)
//   result.rig.joints 3 × 22 (the caller's units), result.rig.skin 22 × V
#pragma once

#include "core/mesh/asset.h"
#include "core/mesh/skin_transfer.h"
#include "core/models/model.h"
#include "core/nn/thread_pool.h"
#include "core/predict/section_centring.h"
#include "core/predict/test_time.h"
#include "core/rig/standard_rig.h"

#include <absl/status/statusor.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace autorig::predict {

using JointMatrix = Eigen::Matrix<float, 3, rig::kNumJoints>;

struct RigRequest {
  const mesh::Matrix3Xf* vertices = nullptr;  // 3 × V, V ≥ 1
  const mesh::Matrix3Xi* faces = nullptr;     // 3 × F (may be empty when V ≥ num_points)
  std::optional<JointMatrix> joints;          // the caller's skeleton: skin only
  std::uint64_t seed = 0;                     // point sampling
};

struct RigTimings {
  double prepare_seconds = 0;   // normalization + sampling (this request)
  double network_seconds = 0;   // the batch's forward passes, shared by its requests
  double transfer_seconds = 0;  // skin transfer to the vertices (this request)
};

struct RigResult {
  rig::StandardRig rig;
  RigTimings timings;
};

struct RiggerOptions {
  std::int64_t num_points = 1024;     // sampled points per mesh (DESIGN.md)
  std::int64_t vertex_samples = 512;  // of which vertices
  // The served skin is pruned to glTF's 4 influences a vertex, none below 0.15 of the sum
  // (docs/model-card.md: a network's softmax leaves small weights on every joint).
  mesh::SkinTransferOptions transfer{.max_influences = 4, .min_weight = 0.15};
  // Test-time resampling and symmetry, served together: each mesh sampled as `clouds`
  // independent clouds, each also mirrored, the joints averaged over all 2·K and the skin
  // carried from every point (core/predict/cloud_ensemble.h, mirror_average.h); 2·K times
  // the network work.  One cloud's joints are mostly the noise of which points it drew: on
  // the 23 validation avatars at rest, j2j 0.0094 (one cloud) → 0.0064 (4 clouds, mirrored),
  // under the template's 0.0079; re-posed 0.0225 → 0.0199; 37 → 239 ms of network at
  // batch 1 (docs/model-card.md).
  bool mirror_average = true;
  int clouds = 4;
  // The predicted wrists re-centred in the mesh's cut across the forearm (section_centring.h):
  // on the 23 validation avatars their error falls by 29 % at rest and re-posed, j2j 0.00638 →
  // 0.00628 and 0.01993 → 0.01947; the other joints' rig conventions are off the middle.
  SectionCentringOptions section_centring{.joints = {rig::kLHand, rig::kRHand}};
  // Memory: the networks run on as many meshes at a time as fit this many clouds (at least
  // one mesh).  A forward of 16 clouds of 1024 points peaks near 0.9 GB (the skin network;
  // 3.4 GB at 64), and per cloud it is no slower than larger ones.
  std::int64_t max_clouds_per_forward = 16;
};

class Rigger {
 public:
  // Either model may be null: without a skeleton model every request must carry joints;
  // without a skin model no skin is predicted (rig.skin stays empty).
  Rigger(std::unique_ptr<models::SkeletonModel<float>> skeleton,
         std::unique_ptr<models::SkinModel<float>> skin, nn::ThreadPool* pool,
         RiggerOptions options = {});

  // Models from checkpoint files (core/nn/checkpoint.h); an empty path leaves that model out.
  static absl::StatusOr<std::unique_ptr<Rigger>> from_checkpoints(
      const std::string& skeleton_checkpoint, const std::string& skin_checkpoint,
      nn::ThreadPool* pool, RiggerOptions options = {});

  // Rigs a batch: one network forward for all requests.  InvalidArgument naming the
  // request index for bad shapes, non-finite vertices, face indices out of range,
  // a degenerate extent or a missing skeleton.
  absl::StatusOr<std::vector<RigResult>> rig(std::span<const RigRequest> requests);

  const models::SkeletonModel<float>* skeleton_model() const { return skeleton_.get(); }
  const models::SkinModel<float>* skin_model() const { return skin_.get(); }

 private:
  std::unique_ptr<models::SkeletonModel<float>> skeleton_;
  std::unique_ptr<models::SkinModel<float>> skin_;
  // The two models above with the test-time averages of options: what rig() runs.
  TestTimeModels run_;
  nn::ThreadPool* pool_;
  RiggerOptions options_;
};

}  // namespace autorig::predict
