#include "core/mesh/webp_fallback.h"

#include "core/mesh/str_cat.h"

// stb's PNG writer compiled here, static (client/ortho_render.cpp has its own copy).
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb/stb_image_write.h>
#include <webp/decode.h>

#include <map>
#include <memory>

namespace autorig::mesh {
namespace {

using nlohmann::json;

constexpr std::string_view kWebp = "EXT_texture_webp";

// The bytes of image `i` when it lives in a bufferView (GLB images do); empty otherwise.
std::string_view image_bytes(const GltfDocument& doc, std::size_t i) {
  const json& image = doc.json["images"][i];
  if (!image.contains("bufferView") || !image["bufferView"].is_number_unsigned()) return {};
  const auto v = image["bufferView"].get<std::size_t>();
  if (v >= doc.json["bufferViews"].size()) return {};
  const json& view = doc.json["bufferViews"][v];
  const auto& data = doc.model.buffers.at(view.value("buffer", std::size_t{0})).data;
  return {reinterpret_cast<const char*>(data.data()) + view.value("byteOffset", std::size_t{0}),
          view.value("byteLength", std::size_t{0})};
}

void append_png(void* context, void* data, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(data), static_cast<std::size_t>(size));
}

// A PNG of the WebP's pixels, or an error saying why not.
absl::StatusOr<std::string> webp_to_png(std::string_view webp, std::int64_t& budget, std::string_view where) {
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(webp.data());
  int width = 0, height = 0;
  if (!WebPGetInfo(bytes, webp.size(), &width, &height))
    return absl::InvalidArgumentError(str_cat(where, ": not a WebP image"));
  const std::int64_t pixels_bytes = std::int64_t{width} * height * 4;
  if (pixels_bytes > budget)
    return absl::ResourceExhaustedError(str_cat(where, ": ", width, " x ", height,
                                                " pixels exceed the decode limit for texture fallbacks"));
  budget -= pixels_bytes;
  const std::unique_ptr<std::uint8_t, void (*)(void*)> rgba(WebPDecodeRGBA(bytes, webp.size(), &width, &height),
                                                            WebPFree);
  if (!rgba) return absl::InvalidArgumentError(str_cat(where, ": the WebP image does not decode"));
  std::string png;
  if (!stbi_write_png_to_func(&append_png, &png, width, height, 4, rgba.get(), width * 4))
    return absl::InternalError(str_cat(where, ": PNG encoding failed"));
  return png;
}

}  // namespace

absl::Status add_webp_png_fallbacks(const GltfDocument& doc, gltf::GlbWriter& w, std::int64_t decode_budget,
                                    std::vector<std::string>& warnings, std::string_view what) {
  json& out = w.json();
  if (!out.contains("textures") || !out["textures"].is_array() || !doc.json.contains("images")) return absl::OkStatus();
  std::map<std::size_t, int> png_of;  // WebP image → its PNG image
  bool all_covered = true;
  for (json& texture : out["textures"]) {
    if (!texture.is_object() || texture.contains("source") || !texture.contains("extensions") ||
        !texture["extensions"].contains(std::string(kWebp)))
      continue;
    const json& ext = texture["extensions"][std::string(kWebp)];
    if (!ext.contains("source") || !ext["source"].is_number_unsigned() ||
        ext["source"].get<std::size_t>() >= doc.json["images"].size()) {
      all_covered = false;
      continue;
    }
    const auto source = ext["source"].get<std::size_t>();
    auto found = png_of.find(source);
    if (found == png_of.end()) {
      const std::string where = str_cat(what, ": image ", source);
      const std::string_view webp = image_bytes(doc, source);
      auto png = webp.empty() ? absl::StatusOr<std::string>(absl::UnimplementedError(
                                    str_cat(where, ": only images stored in the file get a PNG fallback")))
                              : webp_to_png(webp, decode_budget, where);
      if (png.status().code() == absl::StatusCode::kResourceExhausted) return png.status();
      if (!png.ok()) {
        warnings.push_back(str_cat(png.status().message(), "; its textures stay WebP only"));
        all_covered = false;
        png_of.emplace(source, -1);
        continue;
      }
      json image = {{"mimeType", "image/png"}, {"bufferView", w.add_view(png->data(), png->size(), 0)}};
      if (doc.json["images"][source].contains("name")) image["name"] = doc.json["images"][source]["name"];
      out["images"].push_back(std::move(image));
      found = png_of.emplace(source, static_cast<int>(out["images"].size()) - 1).first;
    }
    if (found->second < 0) {
      all_covered = false;
      continue;
    }
    texture["source"] = found->second;
  }
  if (all_covered && out.contains("extensionsRequired") && out["extensionsRequired"].is_array()) {
    json kept = json::array();
    for (const json& e : out["extensionsRequired"])
      if (!(e.is_string() && e.get<std::string>() == kWebp)) kept.push_back(e);
    if (kept.empty()) out.erase("extensionsRequired");
    else out["extensionsRequired"] = std::move(kept);
  }
  return absl::OkStatus();
}

}  // namespace autorig::mesh
