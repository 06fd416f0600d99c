// A file assimp reads (FBX, OBJ + MTL, COLLADA, PLY, STL) as a glTF that keeps what the
// file has beyond positions — meshes and their names, node hierarchy, materials, UVs,
// normals, vertex colours, textures — so the rigged output can be the user's asset
// (gltf_rig_export.h) for these formats too.
//
// assimp reads the file from its folder (so an OBJ finds its .mtl and textures), with only
// aiProcess_Triangulate and aiProcess_ValidateDataStructure (like assimp_import.h); its
// glTF 2 exporter writes a GLB, which is then repacked with the folder (glb_pack.h) so
// external textures are embedded.  The file's old skin, if any, is replaced downstream.
#pragma once

#include "core/mesh/asset.h"
#include "core/mesh/glb_pack.h"

#include "absl/status/statusor.h"

#include <string>

namespace autorig::mesh {

// InvalidArgument when assimp cannot read or convert the file (its message), NotFound
// when it does not exist; files over limits.max_file_bytes are refused before reading.
absl::StatusOr<PackedGlb> assimp_to_glb(const std::string& path, const ImportLimits& limits = {});

}  // namespace autorig::mesh
