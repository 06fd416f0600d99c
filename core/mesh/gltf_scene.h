// The node hierarchy of a glTF model: parents, world transforms (in double, as the file's
// numbers are), and the depth-first order of the scene that is imported.
//
// Every node's world transform is computed, also for nodes outside the scene (a skin may
// name them), each node visited once whatever order the scene lists its roots in.
// Rejected: more than limits.max_nodes nodes or a hierarchy deeper than max_node_depth, a
// child index out of range, a node with two parents, a cycle, a matrix/TRS of the wrong
// length or with NaN/Inf, a zero-length rotation quaternion.  Non-unit quaternions are
// normalized.
#pragma once

#include "core/mesh/asset.h"

#include <tiny_gltf.h>

#include "absl/status/statusor.h"

#include <Eigen/Core>

#include <string_view>
#include <vector>

namespace autorig::mesh {

struct GltfScene {
  std::vector<int> parent;              // per node, −1 for roots
  std::vector<Eigen::Matrix4d> world;   // per node
  std::vector<int> order;               // nodes of the imported scene, depth first (parents first)
  std::vector<int> all_order;           // every node, depth first from every root
};

// The imported scene is model.defaultScene, else scene 0, else every root node.
absl::StatusOr<GltfScene> build_gltf_scene(const tinygltf::Model& model, std::string_view what,
                                           const ImportLimits& limits);

// The skinning matrices of one skin: joint world × inverseBindMatrix, per skin joint
// (identity inverse bind matrices when the skin has none).
absl::StatusOr<std::vector<Eigen::Matrix4d>> skinning_matrices(const tinygltf::Model& model, const GltfScene& scene,
                                                               int skin, std::string_view what);

}  // namespace autorig::mesh
