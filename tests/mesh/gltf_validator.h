// A validator for the glTF 2.0 rules a rigged GLB must obey, for the tests.
//
// It reads the GLB container itself (header, chunk order, lengths, alignment, padding),
// parses the JSON chunk with nlohmann::json for the fields tinygltf drops (buffer
// byteLength, whether byteStride is present), and loads the asset with tinygltf — a reader
// independent of core/mesh/glb_writer — for everything else.  Rules checked, with the
// section of the glTF 2.0 specification they come from:
//   asset         version "2.x", minVersion ≤ version                           (Asset)
//   GLB           magic, version 2, length, JSON chunk first, 4-byte aligned chunks,
//                 BIN chunk ≥ buffer 0 byteLength and at most 3 bytes longer, zero padding,
//                 buffer 0 without uri                       (GLB File Format, GLB-stored Buffer)
//   bufferViews   inside their buffer; byteStride 4..252 and a multiple of 4, only on vertex
//                 attribute views; one kind of data per view; target consistent with use
//   accessors     valid component type / type, count ≥ 1, offsets a multiple of the component
//                 size (in the view and in the buffer), fits its view, vertex attributes
//                 4-byte aligned, views shared by attributes define byteStride, min/max of
//                 the right length and equal to the data, no NaN/Inf       (Accessors, Data
//                                                                             Alignment)
//   primitives    attribute semantics and accessor types (POSITION VEC3 float with min/max,
//                 NORMAL unit VEC3 float, both also in KHR_mesh_quantization's
//                 integer types when the file uses it, JOINTS_n VEC4 u8/u16, WEIGHTS_n VEC4 float or
//                 normalized u8/u16), consecutive sets, as many JOINTS as WEIGHTS sets,
//                 equal counts; indices scalar unsigned, < vertex count, not the restart
//                 value, a multiple of 3 for triangles                         (Meshes)
//   skinning      per vertex: weights ≥ 0, at most one non-zero weight per joint, joints <
//                 skin joint count, float weights sum to 1 (tolerance below; the spec says
//                 SHOULD, this project requires it), normalized integer weights sum to
//                 255 / 65535 exactly, unused joints 0 (SHOULD: a warning)
//                                                                 (Skinned Mesh Attributes)
//   skins         joints non-empty, unique, existing nodes with a common root in the scene
//                 of the skinned node; skeleton is that root or an ancestor of it;
//                 inverseBindMatrices MAT4 float, count ≥ joints, fourth row 0 0 0 1,
//                 invertible; optionally IBM = inverse(world bind matrix)   (Skins, Joint
//                                                                             Hierarchy)
//   nodes         a set of disjoint strict trees (≤ 1 parent, no cycles); not both matrix and
//                 TRS; unit rotation; skin only with a mesh; a mesh with JOINTS/WEIGHTS only
//                 with a skin and vice versa; scene nodes are roots      (Nodes and Hierarchy,
//                                                                        Instantiation, Scenes)
#pragma once

#include <tiny_gltf.h>

#include <string>
#include <string_view>
#include <vector>

namespace autorig::gltfcheck {

struct GltfValidatorOptions {
  double weight_sum_tolerance = 1e-6;  // |Σw − 1| allowed for float weights
  double unit_length_tolerance = 5e-4;  // | |n| − 1 | allowed for NORMAL
  // The exporter's conventions, beyond the spec: each IBM is the inverse of its joint's
  // world matrix in the node hierarchy's pose (so the file opens in its bind pose), and a
  // skinned mesh node carries no transform.
  bool require_rest_bind_pose = true;
  double bind_tolerance = 1e-5;  // max |world·IBM − I|, relative to the joint's distance
  bool require_untransformed_skinned_node = true;
  std::size_t max_messages_per_rule = 5;  // the rest are counted
};

struct GltfValidation {
  std::vector<std::string> errors;    // MUST violations (and the options' requirements)
  std::vector<std::string> warnings;  // SHOULD violations
  tinygltf::Model model;              // what tinygltf loaded (empty if it could not)
  bool ok() const { return errors.empty(); }
  std::string report() const;  // every message, one a line
};

GltfValidation validate_glb(std::string_view bytes, const GltfValidatorOptions& options = {});
GltfValidation validate_glb_file(const std::string& path, const GltfValidatorOptions& options = {});

}  // namespace autorig::gltfcheck
