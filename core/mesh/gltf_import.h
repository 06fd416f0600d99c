// glTF 2.0 / GLB / VRM import (tinygltf, with EXT_meshopt_compression,
// KHR_mesh_quantization and KHR_draco_mesh_compression; see gltf_document.h).
//
// What comes out (RiggedAsset, asset.h):
//   - every triangle primitive of every mesh node of the imported scene, in depth-first
//     node order, primitives in file order; vertices exactly as the accessors hold them (no
//     welding); points and lines are skipped with a warning;
//   - skinned mesh nodes are placed by their skin, as the glTF spec says (the node's own
//     transform is ignored): v = Σ w · (joint world × inverseBindMatrix) · v_local;
//     unskinned ones by their node's world transform, and, if they hang below a joint,
//     bound rigidly (weight 1) to the nearest joint above them;
//   - bones: the union of all skins' joints (several meshes may share one skin or carry
//     copies of it), in depth-first order, each parented to its nearest joint ancestor, with
//     its world transform as bind_world;
//   - the VRM humanoid table (VRM 0.x or 1.0) when present.
// Errors are absl::InvalidArgument naming the input and the element (accessor, node,
// primitive) at fault; nothing partial is returned.
#pragma once

#include "core/mesh/asset.h"
#include "core/mesh/gltf_document.h"

#include "absl/status/statusor.h"

#include <optional>
#include <string>
#include <string_view>

namespace autorig::mesh {

// `base_dir` resolves external buffers and images (nullopt: in-memory input, none
// available).  `source` names the input in messages and RiggedAsset::source.
absl::StatusOr<RiggedAsset> import_gltf(std::string_view bytes, const std::optional<std::string>& base_dir,
                                        const std::string& source, const ImportLimits& limits = {});

// The same from a document already loaded (gltf_document.h); parts carry their GltfSource.
absl::StatusOr<RiggedAsset> import_gltf_document(const GltfDocument& doc, const std::string& source,
                                                 const ImportLimits& limits = {});

}  // namespace autorig::mesh
