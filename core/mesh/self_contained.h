// The file a user has, as bytes a reader without its folder can use — what rigctl predict,
// the batch-predict jobs and rigctl convert send or keep:
//   - a glTF JSON file: packed with the buffers and images it names (glb_pack.h);
//   - OBJ (+ MTL + textures), FBX, COLLADA: converted by assimp to a GLB that keeps their
//     meshes, materials, UVs and textures (assimp_gltf.h), so the rigged output can carry
//     them; if assimp cannot convert it, the file as it is (with a warning);
//   - anything else (GLB, VRM, PLY, STL, npz): as it is.
#pragma once

#include "core/mesh/asset.h"

#include "absl/status/statusor.h"

#include <string>
#include <vector>

namespace autorig::mesh {

struct SelfContained {
  std::string bytes;
  std::string format_hint;  // "glb" when packed or converted, else the file's extension
  std::vector<std::string> warnings;
};

absl::StatusOr<SelfContained> read_self_contained(const std::string& path, const ImportLimits& limits = {});

}  // namespace autorig::mesh
