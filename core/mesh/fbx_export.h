// FBX (binary, version 7.5) of a rigged GLB, through assimp's importer and FBX exporter.
//
// Debian's assimp 5.2.5 writes FBX 7.5 without the 25-byte NULL record that must close
// every nested node list; its own reader does not mind, Blender's (and the FBX SDK's) do
// ("failed to read nested block sentinel").  close_fbx_node_lists() rewrites the node tree
// with those records, adjusting every end offset.
//
// Meant for the merged GLB (glb_export.h: one mesh, the 22 joints): a scene with other
// plain nodes above or beside the joints comes out of assimp as several armatures.
#pragma once

#include "absl/status/statusor.h"

#include <string>
#include <string_view>

namespace autorig::mesh {

absl::StatusOr<std::string> glb_to_fbx(std::string_view glb, std::string_view what);

// A binary FBX ≥ 7500 with each nested node list closed by a NULL record (lists already
// closed stay as they are).  InvalidArgument if the bytes are not such a file or a node's
// offsets do not nest.
absl::StatusOr<std::string> close_fbx_node_lists(std::string_view fbx);

}  // namespace autorig::mesh
