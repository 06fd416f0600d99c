// One self-contained GLB from a glTF file and what it references.
//
// Every bufferView of a loaded document is copied into one BIN buffer at the same view
// index, so accessors, images and extensions that name views stay valid:
//   - external and data: buffers and the GLB chunk all become buffer 0;
//   - EXT_meshopt_compression views are written decoded (gltf_document.h decodes them) and
//     the extension is dropped; KHR_draco_mesh_compression payloads are copied as they are;
//   - images named by a relative uri are read from `base_dir` (inside it only,
//     gltf_paths.h) and embedded as views with their mimeType; data: URIs stay.
// Everything else in the JSON (nodes, materials, extensions, extras) is kept verbatim.
#pragma once

#include "core/mesh/asset.h"
#include "core/mesh/glb_writer.h"
#include "core/mesh/gltf_document.h"

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace autorig::mesh {

// Writes doc's JSON and views into `w` (which must be fresh).  An image that cannot be read
// (no base_dir, missing file, unknown type) keeps its uri and adds a warning; one over the
// remaining `image_budget` bytes is an error.
absl::Status repack_document(const GltfDocument& doc, const std::optional<std::string>& base_dir,
                             std::int64_t image_budget, gltf::GlbWriter& w, std::vector<std::string>& warnings,
                             std::string_view what);

struct PackedGlb {
  std::string glb;
  std::vector<std::string> warnings;
};

// A .gltf/.glb/.vrm (bytes) and the files it references under base_dir, as one GLB.
// Embedded images count against limits.max_file_bytes together with the input.
absl::StatusOr<PackedGlb> pack_glb(std::string_view bytes, const std::optional<std::string>& base_dir,
                                   std::string_view what, const ImportLimits& limits = {});

}  // namespace autorig::mesh
