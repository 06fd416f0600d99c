// The glTF pieces of the 22-joint rig that every GLB exporter here writes the same way:
// the joint nodes, the inverse bind matrices and the JOINTS_n / WEIGHTS_n attributes.
#pragma once

#include "core/mesh/glb_writer.h"
#include "core/mesh/skin_influences.h"
#include "core/rig/standard_rig.h"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <array>
#include <string>
#include <vector>

namespace autorig::mesh {

// Appends the 22 joints to `nodes` (so joint j is node first_index + j, first_index being
// nodes.size() on entry), named by `names`, parented as rig::kParents; local translation =
// joint − parent, identity rotation and scale.  Returns each joint's world bind position as
// a reader composes it from those float translations (relative to where the parent really
// is, so rounding does not accumulate down the chain).
std::array<Eigen::Vector3d, rig::kNumJoints> add_joint_nodes(nlohmann::json& nodes, const rig::StandardRig& rig,
                                                             const std::array<std::string, rig::kNumJoints>& names);

// Inverse bind matrices (16 floats each, column-major) of joints at `world` (unrotated),
// for a mesh whose local space maps to the world by `mesh_to_world`:
// IBM_j = translate(−world_j) · mesh_to_world.
std::vector<float> inverse_bind_matrices(const std::array<Eigen::Vector3d, rig::kNumJoints>& world,
                                         const Eigen::Matrix4d& mesh_to_world = Eigen::Matrix4d::Identity());

// JOINTS_set / WEIGHTS_set (slots 4·set … 4·set+3 of every vertex) as new views and
// accessors of `w`, named in `attributes`.  Joints unsigned byte, or unsigned short.
void add_influence_set(gltf::GlbWriter& w, nlohmann::json& attributes, const Influences& inf, int set,
                       bool ushort_joints);

}  // namespace autorig::mesh
