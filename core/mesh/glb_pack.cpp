#include "core/mesh/glb_pack.h"

#include "core/mesh/gltf_paths.h"
#include "core/mesh/str_cat.h"

#include <algorithm>
#include <cctype>
#include <new>

namespace autorig::mesh {
namespace {

using nlohmann::json;

constexpr std::string_view kMeshopt = "EXT_meshopt_compression";

std::uint64_t uint_or(const json& o, const char* key, std::uint64_t fallback) {
  const auto it = o.find(key);
  return it != o.end() && it->is_number_unsigned() ? it->get<std::uint64_t>() : fallback;
}

// glTF knows these image types (core and KHR_texture_basisu / EXT_texture_webp).
std::string mime_of(std::string_view uri) {
  std::string ext(uri.substr(uri.find_last_of('.') == std::string_view::npos ? uri.size() : uri.find_last_of('.') + 1));
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == "png") return "image/png";
  if (ext == "jpg" || ext == "jpeg") return "image/jpeg";
  if (ext == "webp") return "image/webp";
  if (ext == "ktx2") return "image/ktx2";
  return {};
}

void erase_extension(json& object, std::string_view name) {
  if (!object.contains("extensions") || !object["extensions"].is_object()) return;
  json& extensions = object["extensions"];
  extensions.erase(std::string(name));
  if (extensions.size() == 0) object.erase("extensions");
}

void erase_from_list(json& doc, const char* key, std::string_view name) {
  const auto it = doc.find(key);
  if (it == doc.end() || !it->is_array()) return;
  json kept = json::array();
  for (const json& e : *it)
    if (!(e.is_string() && e.get<std::string>() == name)) kept.push_back(e);
  if (kept.empty()) doc.erase(key);
  else *it = std::move(kept);
}

}  // namespace

absl::Status repack_document(const GltfDocument& doc, const std::optional<std::string>& base_dir,
                             std::int64_t image_budget, gltf::GlbWriter& w, std::vector<std::string>& warnings,
                             std::string_view what) {
  json& out = w.json();
  json views = doc.json.value("bufferViews", json::array());
  out = doc.json;
  out["buffers"] = json::array({json::object()});
  out["bufferViews"] = json::array();
  if (!out.contains("accessors")) out["accessors"] = json::array();
  // Views were range-checked against their buffers when the document was loaded.
  for (std::size_t i = 0; i < views.size(); ++i) {
    json view = views[i];
    const auto buffer = uint_or(view, "buffer", 0), offset = uint_or(view, "byteOffset", 0);
    const auto length = uint_or(view, "byteLength", 0);
    const auto& data = doc.model.buffers.at(buffer).data;
    const int index = w.add_view(data.data() + offset, length, 0);
    view["buffer"] = 0;
    view["byteOffset"] = out["bufferViews"][static_cast<std::size_t>(index)]["byteOffset"];
    erase_extension(view, kMeshopt);
    out["bufferViews"][static_cast<std::size_t>(index)] = std::move(view);
  }
  erase_from_list(out, "extensionsUsed", kMeshopt);
  erase_from_list(out, "extensionsRequired", kMeshopt);

  if (out.contains("images") && out["images"].is_array()) {
    for (std::size_t i = 0; i < out["images"].size(); ++i) {
      json& image = out["images"][i];
      if (!image.is_object() || !image.contains("uri") || !image["uri"].is_string()) continue;
      const std::string uri = image["uri"].get<std::string>();
      if (uri.rfind("data:", 0) == 0) continue;
      const std::string rel = percent_decode(uri);
      const std::string mime = mime_of(rel);
      if (!base_dir || mime.empty()) {
        warnings.push_back(str_cat("image ", i, " \"", rel, "\" kept as an external reference (",
                                   !base_dir ? "no folder to read it from" : "not a PNG, JPEG, WebP or KTX2 name", ")"));
        continue;
      }
      auto bytes = read_relative_file(*base_dir, rel, image_budget, str_cat(what, ": image ", i));
      if (!bytes.ok()) {
        if (bytes.status().code() == absl::StatusCode::kInvalidArgument && safe_relative(rel)) return bytes.status();
        warnings.push_back(str_cat(bytes.status().message(), "; kept as an external reference"));
        continue;
      }
      image_budget -= static_cast<std::int64_t>(bytes->size());
      const int view = w.add_view(bytes->data(), bytes->size(), 0);
      image.erase("uri");
      image["bufferView"] = view;
      image["mimeType"] = mime;
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<PackedGlb> pack_glb(std::string_view bytes, const std::optional<std::string>& base_dir,
                                   std::string_view what, const ImportLimits& limits) {
  try {
    auto doc = load_gltf_document(bytes, base_dir, what, limits);
    if (!doc.ok()) return doc.status();
    PackedGlb out;
    out.warnings = doc->warnings;
    gltf::GlbWriter w;
    if (auto st = repack_document(*doc, base_dir, limits.max_file_bytes - static_cast<std::int64_t>(bytes.size()), w,
                                  out.warnings, what);
        !st.ok())
      return st;
    auto glb = w.finish();
    if (!glb.ok()) return glb.status();
    out.glb = std::move(*glb);
    return out;
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(str_cat(what, ": out of memory while packing"));
  }
}

}  // namespace autorig::mesh
