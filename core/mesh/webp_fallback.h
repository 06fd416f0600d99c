// PNG fallbacks for EXT_texture_webp textures, the way the extension provides for: a texture
// whose only image is WebP (extensions.EXT_texture_webp.source, no core `source`) gets a
// core `source` — a PNG of the same pixels — so a reader without WebP (Blender 3.4's glTF
// importer, older engines) shows it, while readers with WebP keep using the WebP image.
// The WebP images stay byte for byte; EXT_texture_webp leaves extensionsRequired once every
// WebP texture has a fallback (it stays in extensionsUsed).
#pragma once

#include "core/mesh/glb_writer.h"
#include "core/mesh/gltf_document.h"

#include "absl/status/status.h"

#include <string>
#include <string_view>
#include <vector>

namespace autorig::mesh {

// `w` holds doc's JSON and views (repack_document, glb_pack.h).  Decoded pixels count
// against `decode_budget` bytes (width · height · 4 per image): over it is an error.
// An image that does not decode is a warning (its texture keeps WebP only).
absl::Status add_webp_png_fallbacks(const GltfDocument& doc, gltf::GlbWriter& w, std::int64_t decode_budget,
                                    std::vector<std::string>& warnings, std::string_view what);

}  // namespace autorig::mesh
