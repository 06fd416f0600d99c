// The user's own glTF / GLB / VRM scene with the 22-joint rig added: the rigged file is
// their file.
//
// The output is the input's JSON kept verbatim (nodes, names, hierarchy, meshes, materials,
// textures, samplers, images, UVs, normals, tangents, vertex colours, morph targets and
// their names, animations, extensions, extras), repacked into one GLB (glb_pack.h), with:
//   - every old skin removed (node.skin, skins[], JOINTS_n / WEIGHTS_n attributes); the old
//     joint nodes stay as plain nodes, since meshes or props may hang below them;
//   - the 22 joints appended as new nodes, hips a root of the imported scene;
//   - every mesh node of the imported scene skinned to them: JOINTS_0/WEIGHTS_0 (and _1
//     above 4 influences) from the rig's skin, carried to each primitive's own vertices
//     (the importer's vertex order, MeshPart::gltf); a mesh drawn by two nodes is copied
//     so each gets its own weights; point and line primitives are bound to the hips;
//   - one skin per distinct mesh-to-world placement: the inverse bind matrices fold the
//     node's bind placement in (IBM_j = translate(−joint_j) · M), so vertices stay in
//     their local space untouched.  A skinned node whose old skin did not place all its
//     vertices by one matrix (saved posed) gets its bind-pose positions baked into a new
//     POSITION (a warning says normals and morph targets stay in the old frame);
//   - VRM (input, or on request — a VRMC_vrm 1.0 extension is added): the humanoid bone table (VRM 0.x `VRM`, 1.0 `VRMC_vrm`) names the new joints
//     (entries for bones outside the 22 are dropped), the 0.x firstPersonBone the new head;
//   - on request, PNG fallbacks for WebP-only textures.
#pragma once

#include "core/mesh/asset.h"
#include "core/mesh/glb_export.h"
#include "core/rig/standard_rig.h"

#include "absl/status/statusor.h"

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace autorig::mesh {

struct RiggedSceneOptions {
  JointNaming naming = JointNaming::kVrm;  // VRM inputs always get VRM names
  int max_influences = 4;                  // 1..8
  // WebP-only textures also get a PNG of their pixels (webp_fallback.h), for readers
  // without EXT_texture_webp such as Blender 3.4.  Costs a decode and encode per image.
  bool png_texture_fallback = false;
  // Write a VRM 1.0 file: a VRMC_vrm extension is added when the input has none (meta:
  // `vrm_name`, author unknown, the VRM Public License 1.0), its humanoid the 22 joints.
  bool vrm = false;
  std::string vrm_name = "autorig";
};

struct RiggedScene {
  std::string glb;
  std::int64_t truncated_vertices = 0;   // had more influences than max_influences
  std::int64_t unweighted_vertices = 0;  // had none; bound to their nearest joint
  double max_dropped_weight = 0;
  std::vector<std::string> warnings;
};

// True for input the scene exporter takes (glTF JSON, GLB, VRM), by content.
bool is_gltf_family(std::string_view bytes);

// `input`: the file's bytes (external files under base_dir, nullopt for none); `rig`: joints
// in the file's world units and a 22 × V skin over the vertices import_gltf gives for it.
// InvalidArgument if the skin does not match that import, or for bad options.
absl::StatusOr<RiggedScene> export_rigged_gltf(std::string_view input, const std::optional<std::string>& base_dir,
                                               const std::string& source, const rig::StandardRig& rig,
                                               const RiggedSceneOptions& options = {},
                                               const ImportLimits& limits = {});

}  // namespace autorig::mesh
