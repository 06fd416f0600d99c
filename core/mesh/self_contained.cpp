#include "core/mesh/self_contained.h"

#include "core/mesh/assimp_gltf.h"
#include "core/mesh/glb_pack.h"
#include "core/mesh/str_cat.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace autorig::mesh {

absl::StatusOr<SelfContained> read_self_contained(const std::string& path, const ImportLimits& limits) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return absl::NotFoundError(str_cat(path, ": cannot open: ", ec.message()));
  if (static_cast<std::int64_t>(size) > limits.max_file_bytes)
    return absl::InvalidArgumentError(str_cat(path, ": ", size, " bytes exceed the file size limit of ", limits.max_file_bytes));
  std::string ext = std::filesystem::path(path).extension().string();
  if (!ext.empty()) ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  SelfContained out;
  out.format_hint = ext;
  if (ext == "obj" || ext == "fbx" || ext == "dae") {
    auto converted = limits.assimp_converter ? limits.assimp_converter(path, limits) : assimp_to_glb(path, limits);
    if (converted.ok()) {
      out.bytes = std::move(converted->glb);
      out.format_hint = "glb";
      out.warnings = std::move(converted->warnings);
      return out;
    }
    out.warnings.push_back(str_cat(converted.status().message(), "; sent as it is (no materials or textures)"));
  }
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) return absl::NotFoundError(str_cat(path, ": read failed"));
  out.bytes = std::move(text).str();
  const auto first = out.bytes.find_first_not_of(" \t\r\n\xEF\xBB\xBF");
  if (first == std::string::npos || out.bytes[first] != '{') return out;
  const std::string dir = std::filesystem::path(path).parent_path().string();
  auto packed = pack_glb(out.bytes, dir.empty() ? "." : dir, path, limits);
  if (!packed.ok()) return packed.status();
  out.bytes = std::move(packed->glb);
  out.format_hint = "glb";
  out.warnings.insert(out.warnings.end(), packed->warnings.begin(), packed->warnings.end());
  return out;
}

}  // namespace autorig::mesh
