// Rigged GLB export: a RiggedAsset's geometry skinned to a StandardRig (22 joints).
//
// What the file holds (glTF 2.0, one buffer in the BIN chunk):
//   node 0        the mesh node: mesh 0, skin 0, no transform (glTF ignores a skinned
//                 node's transform anyway; leaving it out keeps every reader in agreement)
//   nodes 1..22   the joints in kJointNames order, parented as kParents, named VRM-style
//                 (hips … leftToes) or Mixamo-style (mixamorig:Hips …); local translation =
//                 joint position − parent position, identity rotation and scale
//   scene 0       roots [mesh node, hips]; skin.skeleton = hips
//   mesh 0        one triangle primitive with every vertex in the asset's order (no welding,
//                 no reordering): POSITION (with min/max), NORMAL (given or computed),
//                 JOINTS_0 (unsigned byte) / WEIGHTS_0 (float) and, above 4 influences,
//                 JOINTS_1 / WEIGHTS_1; indices unsigned short or unsigned int
//   skin 0        joints = nodes 1..22, inverseBindMatrices = inverse of each joint's world
//                 bind matrix (a pure translation, computed from the same float local
//                 translations a reader composes, so bind pose × IBM is the identity)
// Positions and joints stay in the caller's units and placement: nothing is normalized.
// Weights: top-k per vertex (core/mesh/skin_influences.h), renormalized, unused slots 0.
#pragma once

#include "core/mesh/asset.h"
#include "core/rig/standard_rig.h"

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace autorig::mesh {

enum class JointNaming {
  kVrm,       // VRM humanoid bone names: hips, spine, chest, upperChest, …, leftToes
  kMixamo,    // mixamorig:Hips, mixamorig:Spine, …, mixamorig:LeftToeBase
  kStandard,  // the project's own names (core/rig/skeleton.h): hips, l_upper_arm, …
};

// The name a joint gets in an exported file.
std::string_view export_joint_name(int joint, JointNaming naming);
std::array<std::string, rig::kNumJoints> export_joint_names(JointNaming naming);

struct GlbExportOptions {
  JointNaming naming = JointNaming::kVrm;
  int max_influences = 4;  // 1..8; above 4 a second set JOINTS_1/WEIGHTS_1 is written
  bool joints_as_ushort = false;  // JOINTS_n as unsigned short instead of unsigned byte
  // Vertex normals (3 × V, any length; normalized on write).  When null and
  // compute_normals is set, area-weighted normals of the faces around each vertex are
  // written (without NORMAL a glTF reader must shade flat).
  const Matrix3Xf* normals = nullptr;
  bool compute_normals = true;
  std::string mesh_name = "body";
};

struct GlbExport {
  std::string glb;  // the file's bytes
  std::int64_t truncated_vertices = 0;   // had more influences than max_influences
  std::int64_t unweighted_vertices = 0;  // had none; bound to their nearest joint
  double max_dropped_weight = 0;         // largest weight share truncation dropped
};

// Fails with InvalidArgument (and names the problem) on: no vertices or faces, a face
// index out of range, non-finite positions, joints, normals or weights, a skin that is not
// 22 × V, bad options.
absl::StatusOr<GlbExport> export_glb(const RiggedAsset& geometry, const rig::StandardRig& rig,
                                     const GlbExportOptions& options = {});
// export_glb, then writes the bytes to `path`.
absl::StatusOr<GlbExport> write_glb(const std::string& path, const RiggedAsset& geometry,
                                    const rig::StandardRig& rig,
                                    const GlbExportOptions& options = {});

}  // namespace autorig::mesh
