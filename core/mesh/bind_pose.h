// Vertices of a skinned mesh placed in the bind pose, for importers whose formats store
// mesh-local positions plus per-bone skinning matrices (glTF: joint world × inverse bind
// matrix; assimp: bone node world × offset matrix):
//   v_world = Σ_k w_k · M_{s_k} · v  /  Σ_k w_k
// A vertex with no positive weight falls back to `fallback` · v (the mesh node's world
// transform) and is counted.
#pragma once

#include "core/mesh/asset.h"

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace autorig::mesh {

// Influences of n vertices in compressed rows: vertex v owns entries
// [offsets[v], offsets[v+1]) of `slots` (indices into the caller's matrices) and `weights`.
// Not skin_influences.h's Influences (top-k slots): one name for both was an ODR violation,
// two layouts behind one StatusOr<Influences> in the same program (found by fuzz_predict_request).
struct BindInfluences {
  std::vector<std::int64_t> offsets = {0};  // n + 1
  std::vector<int> slots;
  std::vector<float> weights;

  void add(int slot, float w) { slots.push_back(slot), weights.push_back(w); }
  void end_vertex() { offsets.push_back(static_cast<std::int64_t>(slots.size())); }
  std::int64_t vertices() const { return static_cast<std::int64_t>(offsets.size()) - 1; }
};

// local: 3 × n.  Returns 3 × n world positions; `unweighted` (if given) gets the count of
// fallback vertices.
Matrix3Xf bind_pose_positions(const Matrix3Xf& local, const BindInfluences& influences,
                              const std::vector<Eigen::Matrix4d>& matrices, const Eigen::Matrix4d& fallback,
                              std::int64_t* unweighted);

// All of `local` through one transform (unskinned meshes).
Matrix3Xf transform_positions(const Matrix3Xf& local, const Eigen::Matrix4d& m);

}  // namespace autorig::mesh
