#include "core/mesh/gltf_document.h"

#include "core/io/bounded_json.h"
#include "core/mesh/gltf_container.h"
#include "core/mesh/gltf_meshopt.h"
#include "core/mesh/gltf_paths.h"

#include "core/mesh/str_cat.h"

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <new>
#include <utility>

namespace autorig::mesh {
namespace {

using nlohmann::json;

constexpr int kMaxJsonDepth = 64;
constexpr std::string_view kPseudoPrefix = "autorig-buffer:";

// Extensions that change geometry and are handled here; anything about materials,
// textures, lights or cameras does not affect what is imported.
bool extension_supported(std::string_view e) {
  if (e == "EXT_meshopt_compression" || e == "KHR_mesh_quantization" || e == "KHR_draco_mesh_compression")
    return true;
  for (std::string_view prefix : {"KHR_materials_", "KHR_texture_", "EXT_texture_", "KHR_lights_", "MSFT_texture_"})
    if (e.substr(0, prefix.size()) == prefix) return true;
  return false;
}

absl::Status bad(std::string_view what, std::string_view msg) {
  return absl::InvalidArgumentError(str_cat(what, ": ", msg));
}

std::optional<std::uint64_t> as_uint(const json& o, const char* key) {
  const auto it = o.find(key);
  if (it == o.end()) return std::nullopt;
  if (it->is_number_unsigned()) return it->get<std::uint64_t>();
  if (it->is_number_integer() && it->get<std::int64_t>() >= 0) return static_cast<std::uint64_t>(it->get<std::int64_t>());
  return std::nullopt;
}

// tinygltf's view of the file system: our buffers by pseudo name, images by existence only.
struct FsContext {
  std::vector<std::vector<unsigned char>> buffers;
  std::optional<std::string> base_dir;
};

std::optional<std::size_t> pseudo_index(std::string_view path) {
  if (path.substr(0, 2) == "./") path.remove_prefix(2);
  if (path.substr(0, kPseudoPrefix.size()) != kPseudoPrefix) return std::nullopt;
  path.remove_prefix(kPseudoPrefix.size());
  std::size_t i = 0;
  const auto [ptr, ec] = std::from_chars(path.data(), path.data() + path.size(), i);
  if (ec != std::errc() || ptr != path.data() + path.size()) return std::nullopt;
  return i;
}

bool fs_exists(const std::string& path, void* user) {
  const auto* ctx = static_cast<const FsContext*>(user);
  if (const auto i = pseudo_index(path)) return *i < ctx->buffers.size();
  if (!ctx->base_dir || !safe_relative(path)) return false;
  std::error_code ec;
  return std::filesystem::is_regular_file(std::filesystem::path(*ctx->base_dir) / path, ec);
}

std::string fs_expand(const std::string& path, void*) { return path; }

bool fs_read(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user) {
  auto* ctx = static_cast<FsContext*>(user);
  if (const auto i = pseudo_index(path)) {
    if (*i >= ctx->buffers.size()) {
      if (err) *err = "no such buffer";
      return false;
    }
    *out = std::move(ctx->buffers[*i]);
    return true;
  }
  out->assign(1, 0);  // an image: present, but never decoded
  return true;
}

bool fs_write(std::string*, const std::string&, const std::vector<unsigned char>&, void*) { return false; }

bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;
}

absl::StatusOr<std::vector<unsigned char>> read_external(const std::string& uri, const std::optional<std::string>& base_dir,
                                                         std::uint64_t byte_length, std::int64_t& file_budget,
                                                         std::string_view what, std::size_t index) {
  const std::string rel = percent_decode(uri);
  if (!base_dir)
    return bad(what, str_cat("buffer ", index, " refers to external file \"", rel,
                                  "\", which cannot be read when importing from memory"));
  if (!safe_relative(rel))
    return bad(what, str_cat("buffer ", index, " uri \"", rel, "\" is not a relative path inside the file's directory"));
  const std::filesystem::path path = std::filesystem::path(*base_dir) / rel;
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return absl::NotFoundError(str_cat(what, ": buffer ", index, ": cannot open \"", path.string(), "\""));
  const std::streamoff size = in.tellg();
  if (size < 0 || static_cast<std::uint64_t>(size) < byte_length)
    return bad(what, str_cat("buffer ", index, " \"", rel, "\" has ", size, " bytes, byteLength declares ", byte_length,
                                  " (truncated)"));
  if (static_cast<std::int64_t>(byte_length) > file_budget)
    return bad(what, str_cat("buffer ", index, " \"", rel, "\" exceeds the file size limit"));
  file_budget -= static_cast<std::int64_t>(byte_length);
  std::vector<unsigned char> data(static_cast<std::size_t>(byte_length));
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(data.size())))
    return bad(what, str_cat("buffer ", index, " \"", rel, "\": read failed"));
  return data;
}

bool is_meshopt_fallback(const json& buffer) {
  const auto e = buffer.find("extensions");
  if (e == buffer.end() || !e->is_object()) return false;
  const auto m = e->find("EXT_meshopt_compression");
  if (m == e->end() || !m->is_object()) return false;
  const auto f = m->find("fallback");
  return f != m->end() && f->is_boolean() && f->get<bool>();
}

// meshoptimizer's codecs cannot expand more than 64:1 (an all-zero vertex stream: 2 header
// bits per 16 bytes; real avatars reach 61:1); 4× that leaves room for its later versions.
constexpr std::uint64_t kMaxMeshoptExpansion = 256;
constexpr std::uint64_t kMeshoptSlackBytes = 4096;  // per view: the codecs' headers and tails

// The bytes a meshopt fallback buffer really needs: the end of the last compressed view that
// decodes into it, each view's decoded size bounded by its compressed bytes.  So a file
// cannot make us zero-fill more than ~256 times what it holds.
absl::StatusOr<std::uint64_t> meshopt_fallback_extent(const json& doc, std::size_t buffer, std::string_view what) {
  std::uint64_t end = 0;
  const auto views = doc.find("bufferViews");
  if (views == doc.end() || !views->is_array()) return end;
  for (std::size_t v = 0; v < views->size(); ++v) {
    const json& view = (*views)[v];
    if (!view.is_object() || as_uint(view, "buffer") != buffer) continue;
    const auto length = as_uint(view, "byteLength");
    const auto offset = view.contains("byteOffset") ? as_uint(view, "byteOffset") : std::optional<std::uint64_t>(0);
    const auto ext = view.find("extensions");
    const json* m = ext != view.end() && ext->is_object() && ext->contains("EXT_meshopt_compression")
                        ? &(*ext)["EXT_meshopt_compression"]
                        : nullptr;
    const auto compressed = m && m->is_object() ? as_uint(*m, "byteLength") : std::nullopt;
    if (!length || !offset || !compressed)
      return bad(what, str_cat("bufferView ", v, " uses the meshopt fallback buffer ", buffer,
                               " without an EXT_meshopt_compression byteLength"));
    if (*compressed > (UINT64_MAX - kMeshoptSlackBytes) / kMaxMeshoptExpansion ||
        *length > *compressed * kMaxMeshoptExpansion + kMeshoptSlackBytes)
      return bad(what, str_cat("bufferView ", v, " would decode ", *length, " bytes from ", *compressed,
                               " compressed ones, more than meshopt can (", kMaxMeshoptExpansion, ":1)"));
    if (*offset > UINT64_MAX - *length) return bad(what, str_cat("bufferView ", v, " byteOffset overflows"));
    end = std::max(end, *offset + *length);
  }
  return end;
}

// Resolves every buffer's bytes and rewrites its uri to a pseudo name (in `patched`).
absl::Status prepare_buffers(const json& doc, json& patched, const GltfContainer& c, const std::optional<std::string>& base_dir,
                             std::string_view what, const ImportLimits& limits, FsContext& fs,
                             std::vector<std::uint64_t>& lengths) {
  const auto it = doc.find("buffers");
  if (it == doc.end()) return absl::OkStatus();
  if (!it->is_array()) return bad(what, "\"buffers\" is not an array");
  std::int64_t decode_budget = limits.max_decoded_bytes;
  std::int64_t file_budget = limits.max_file_bytes;
  fs.buffers.resize(it->size());
  for (std::size_t i = 0; i < it->size(); ++i) {
    const json& b = (*it)[i];
    if (!b.is_object()) return bad(what, str_cat("buffer ", i, " is not an object"));
    const auto len = as_uint(b, "byteLength");
    if (!len || *len == 0) return bad(what, str_cat("buffer ", i, " needs a positive integer byteLength"));
    lengths.push_back(*len);
    const auto uri = b.find("uri");
    if (uri != b.end() && uri->is_string()) {
      const std::string u = uri->get<std::string>();
      if (u.substr(0, 5) == "data:") continue;  // tinygltf decodes it (its size is checked there)
      auto data = read_external(u, base_dir, *len, file_budget, what, i);
      if (!data.ok()) return data.status();
      fs.buffers[i] = std::move(*data);
    } else if (uri != b.end()) {
      return bad(what, str_cat("buffer ", i, " uri is not a string"));
    } else if (c.binary && i == 0) {
      if (*len > c.bin.size())
        return bad(what, str_cat("buffer 0 declares ", *len, " bytes, the GLB BIN chunk has ", c.bin.size(),
                                      c.bin.empty() ? " (no BIN chunk)" : " (truncated)"));
      fs.buffers[i].assign(c.bin.begin(), c.bin.begin() + static_cast<std::ptrdiff_t>(*len));
    } else if (is_meshopt_fallback(b)) {
      auto extent = meshopt_fallback_extent(doc, i, what);
      if (!extent.ok()) return extent.status();
      if (*len > *extent + kMeshoptSlackBytes)
        return bad(what, str_cat("meshopt fallback buffer ", i, " declares ", *len,
                                 " bytes; the compressed views decoding into it cover ", *extent));
      if (static_cast<std::int64_t>(std::min<std::uint64_t>(*len, INT64_MAX)) > decode_budget)
        return bad(what, str_cat("EXT_meshopt_compression buffers declare more than the limit of ",
                                      limits.max_decoded_bytes, " decoded bytes"));
      decode_budget -= static_cast<std::int64_t>(*len);
      fs.buffers[i].assign(static_cast<std::size_t>(*len), 0);  // decoded into after parsing
    } else {
      return bad(what, str_cat("buffer ", i, " has no uri (only the first buffer of a GLB may omit it)"));
    }
    patched["buffers"][i]["uri"] = str_cat(kPseudoPrefix, i);
  }
  return absl::OkStatus();
}

absl::Status check_buffer_views(const json& doc, const std::vector<std::uint64_t>& lengths, std::string_view what) {
  const auto it = doc.find("bufferViews");
  if (it == doc.end()) return absl::OkStatus();
  if (!it->is_array()) return bad(what, "\"bufferViews\" is not an array");
  for (std::size_t i = 0; i < it->size(); ++i) {
    const json& v = (*it)[i];
    if (!v.is_object()) return bad(what, str_cat("bufferView ", i, " is not an object"));
    const auto buffer = as_uint(v, "buffer");
    const auto length = as_uint(v, "byteLength");
    const auto offset = v.contains("byteOffset") ? as_uint(v, "byteOffset") : std::optional<std::uint64_t>(0);
    if (!buffer || !length || !offset)
      return bad(what, str_cat("bufferView ", i, " needs integer buffer, byteLength (and byteOffset)"));
    if (*buffer >= lengths.size())
      return bad(what, str_cat("bufferView ", i, " names buffer ", *buffer, ", which does not exist"));
    const std::uint64_t size = lengths[*buffer];
    if (*offset > size || *length > size - *offset)
      return bad(what, str_cat("bufferView ", i, " [", *offset, ", +", *length, ") exceeds buffer ", *buffer, " of ",
                                    size, " bytes"));
    if (v.contains("byteStride")) {
      const auto stride = as_uint(v, "byteStride");
      if (!stride || *stride < 4 || *stride > 252 || *stride % 4 != 0)
        return bad(what, str_cat("bufferView ", i, " byteStride must be a multiple of 4 in [4, 252]"));
    }
  }
  return absl::OkStatus();
}

absl::Status check_required_extensions(const json& doc, std::string_view what) {
  const auto it = doc.find("extensionsRequired");
  if (it == doc.end()) return absl::OkStatus();
  if (!it->is_array()) return bad(what, "\"extensionsRequired\" is not an array");
  for (const json& e : *it) {
    if (!e.is_string()) return bad(what, "\"extensionsRequired\" holds a non-string");
    if (!extension_supported(e.get<std::string>()))
      return absl::UnimplementedError(str_cat(what, ": requires unsupported extension ", e.get<std::string>()));
  }
  return absl::OkStatus();
}

// Draco primitives' index accessors have no bufferView; tinygltf 2.7 refuses that.
void hide_draco_indices(json& patched) {
  auto meshes = patched.find("meshes");
  if (meshes == patched.end() || !meshes->is_array()) return;
  for (json& m : *meshes) {
    if (!m.is_object() || !m.contains("primitives") || !m["primitives"].is_array()) continue;
    for (json& p : m["primitives"]) {
      if (!p.is_object()) continue;
      const auto e = p.find("extensions");
      if (e != p.end() && e->is_object() && e->contains("KHR_draco_mesh_compression")) p.erase("indices");
    }
  }
}

void append_lines(std::string_view text, std::vector<std::string>& out, std::string_view prefix) {
  while (!text.empty()) {
    const std::size_t nl = text.find('\n');
    const std::string_view line = text.substr(0, nl);
    if (!line.empty()) out.push_back(str_cat(prefix, line));
    if (nl == std::string_view::npos) break;
    text.remove_prefix(nl + 1);
  }
}

absl::StatusOr<GltfDocument> load(std::string_view bytes, const std::optional<std::string>& base_dir,
                                  std::string_view what, const ImportLimits& limits) {
  if (static_cast<std::int64_t>(bytes.size()) > limits.max_file_bytes)
    return bad(what, str_cat(bytes.size(), " bytes exceed the file size limit of ", limits.max_file_bytes));
  auto container = split_gltf_container(bytes, what);
  if (!container.ok()) return container.status();
  if (auto st = io::check_json_depth(container->json, kMaxJsonDepth, what); !st.ok()) return st;

  GltfDocument doc;
  doc.binary = container->binary;
  try {
    doc.json = json::parse(container->json);
  } catch (const json::exception& e) {
    return bad(what, str_cat("invalid JSON: ", e.what()));
  }
  if (!doc.json.is_object()) return bad(what, "the glTF JSON is not an object");
  if (auto st = check_required_extensions(doc.json, what); !st.ok()) return st;

  json patched = doc.json;
  FsContext fs;
  fs.base_dir = base_dir;
  std::vector<std::uint64_t> lengths;
  if (auto st = prepare_buffers(doc.json, patched, *container, base_dir, what, limits, fs, lengths); !st.ok()) return st;
  if (auto st = check_buffer_views(doc.json, lengths, what); !st.ok()) return st;
  hide_draco_indices(patched);
  const std::string text = patched.dump();

  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&skip_image, nullptr);
  loader.SetFsCallbacks(tinygltf::FsCallbacks{&fs_exists, &fs_expand, &fs_read, &fs_write, &fs});
  std::string err, warn;
  const bool ok = loader.LoadASCIIFromString(&doc.model, &err, &warn, text.data(), static_cast<unsigned>(text.size()), "");
  if (!ok) {
    while (!err.empty() && err.back() == '\n') err.pop_back();
    return bad(what, str_cat("glTF rejected: ", err.empty() ? "(no reason given)" : err));
  }
  append_lines(warn, doc.warnings, "");
  append_lines(err, doc.warnings, "");
  if (doc.model.buffers.size() != lengths.size()) return bad(what, "buffers were not all loaded");
  if (auto st = decode_meshopt_views(doc.json, doc.model, what); !st.ok()) return st;
  return doc;
}

}  // namespace

absl::StatusOr<GltfDocument> load_gltf_document(std::string_view bytes, const std::optional<std::string>& base_dir,
                                                std::string_view what, const ImportLimits& limits) {
  try {
    return load(bytes, base_dir, what, limits);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(str_cat(what, ": out of memory while parsing"));
  } catch (const std::exception& e) {  // tinygltf and nlohmann throw on some malformed input
    return bad(what, str_cat("malformed glTF: ", e.what()));
  }
}

}  // namespace autorig::mesh
