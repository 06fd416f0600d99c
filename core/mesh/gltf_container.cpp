#include "core/mesh/gltf_container.h"

#include "core/mesh/str_cat.h"

#include <cstdint>

namespace autorig::mesh {
namespace {

constexpr std::uint32_t kGlbMagic = 0x46546C67;  // "glTF"
constexpr std::uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
constexpr std::uint32_t kChunkBin = 0x004E4942;   // "BIN\0"

std::uint32_t u32(std::string_view b, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i)
    v |= static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + static_cast<std::size_t>(i)])) << (8 * i);
  return v;
}

absl::Status bad(std::string_view what, std::string_view msg) {
  return absl::InvalidArgumentError(str_cat(what, ": ", msg));
}

}  // namespace

absl::StatusOr<GltfContainer> split_gltf_container(std::string_view bytes, std::string_view what) {
  GltfContainer c;
  if (bytes.size() < 4 || u32(bytes, 0) != kGlbMagic) {
    c.json = bytes;
    // A UTF-8 byte order mark is allowed by some writers; JSON parsers reject it.
    if (c.json.substr(0, 3) == "\xEF\xBB\xBF") c.json.remove_prefix(3);
    const std::size_t start = c.json.find_first_not_of(" \t\r\n");
    if (start == std::string_view::npos || c.json[start] != '{')
      return bad(what, "neither a GLB container nor glTF JSON (expected 'glTF' magic or '{')");
    return c;
  }
  c.binary = true;
  if (bytes.size() < 20) return bad(what, str_cat("GLB truncated: ", bytes.size(), " bytes, the header and first chunk header need 20"));
  const std::uint32_t version = u32(bytes, 4), length = u32(bytes, 8);
  if (version != 2) return bad(what, str_cat("GLB version ", version, " (only 2 is supported)"));
  if (length != bytes.size())
    return bad(what, str_cat("GLB header declares ", length, " bytes, the input has ", bytes.size(),
                                  length > bytes.size() ? " (truncated)" : " (trailing bytes)"));
  std::size_t at = 12;
  bool first = true, have_bin = false;
  while (at < bytes.size()) {
    if (bytes.size() - at < 8) return bad(what, str_cat("GLB chunk header at byte ", at, " is truncated"));
    const std::uint32_t chunk_len = u32(bytes, at), type = u32(bytes, at + 4);
    at += 8;
    if (chunk_len > bytes.size() - at)
      return bad(what, str_cat("GLB chunk at byte ", at - 8, " declares ", chunk_len, " bytes, only ",
                                    bytes.size() - at, " remain"));
    const std::string_view data = bytes.substr(at, chunk_len);
    if (first) {
      if (type != kChunkJson) return bad(what, "GLB first chunk is not JSON");
      c.json = data;
      first = false;
    } else if (type == kChunkBin) {
      if (have_bin) return bad(what, "GLB has more than one BIN chunk");
      have_bin = true;
      c.bin = data;
    } else if (type == kChunkJson) {
      return bad(what, "GLB has more than one JSON chunk");
    }  // chunks of unknown type are skipped, as the spec says
    at += chunk_len;
    // Chunks are 4-byte aligned; tolerate writers that omit the final padding.
    while (at % 4 != 0 && at < bytes.size()) ++at;
  }
  if (first) return bad(what, "GLB has no JSON chunk");
  return c;
}


}  // namespace autorig::mesh
