#include "core/mesh/import.h"

#include "core/mesh/assimp_import.h"
#include "core/mesh/gltf_import.h"
#include "core/mesh/npz_import.h"
#include "core/mesh/obj_import.h"
#include "core/mesh/str_cat.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>

namespace autorig::mesh {
namespace {

std::string normalize_hint(std::string_view hint) {
  if (const auto slash = hint.find_last_of("/\\"); slash != std::string_view::npos) hint.remove_prefix(slash + 1);
  if (const auto dot = hint.find_last_of('.'); dot != std::string_view::npos) hint.remove_prefix(dot + 1);
  std::string h(hint);
  for (char& c : h) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (h == "vrm") return "glb";  // VRM is GLB with extensions
  return h;
}

bool starts_with(std::string_view s, std::string_view p) { return s.substr(0, p.size()) == p; }

std::string_view skip_ws(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r' || s.front() == '\n')) s.remove_prefix(1);
  return s;
}

bool binary_stl(std::string_view b) {
  if (b.size() < 84) return false;
  std::uint32_t n = 0;
  for (int i = 0; i < 4; ++i) n |= static_cast<std::uint32_t>(static_cast<unsigned char>(b[80 + static_cast<std::size_t>(i)])) << (8 * i);
  return 84 + 50ull * n == b.size();
}

absl::StatusOr<std::string> read_file(const std::string& path, const ImportLimits& limits) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return absl::NotFoundError(str_cat(path, ": cannot open (", ec.message(), ")"));
  if (size > static_cast<std::uintmax_t>(limits.max_file_bytes))
    return absl::InvalidArgumentError(str_cat(path, ": ", size, " bytes exceed the file size limit of ", limits.max_file_bytes));
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(str_cat(path, ": cannot open"));
  std::string data(static_cast<std::size_t>(size), '\0');
  if (!in.read(data.data(), static_cast<std::streamsize>(data.size())))
    return absl::DataLossError(str_cat(path, ": read failed"));
  return data;
}

absl::StatusOr<RiggedAsset> dispatch(std::string_view bytes, const std::string& format, const std::optional<std::string>& base_dir,
                                     const std::string& source, const ImportLimits& limits) {
  if (format == "glb" || format == "gltf") return import_gltf(bytes, base_dir, source, limits);
  if (format == "npz") return import_npz(bytes, source, limits);
  if (format == "obj") return import_obj(bytes, source, limits);
  if (format == "fbx" || format == "dae" || format == "ply" || format == "stl")
    return limits.assimp_reader ? limits.assimp_reader(bytes, format, source, limits)
                                : import_assimp_bytes(bytes, format, source, limits);
  return absl::UnimplementedError(str_cat(source, ": unrecognized format (supported: glb gltf vrm fbx obj dae ply stl npz)"));
}

}  // namespace

const std::vector<std::string>& supported_extensions() {
  static const std::vector<std::string> kExt = {"glb", "gltf", "vrm", "fbx", "obj", "dae", "ply", "stl", "npz"};
  return kExt;
}

std::string detect_format(std::string_view b, std::string_view format_hint) {
  if (starts_with(b, "glTF")) return "glb";
  if (starts_with(b, "PK\x03\x04") || starts_with(b, "PK\x05\x06")) return "npz";
  if (starts_with(b, "Kaydara FBX Binary")) return "fbx";
  if (starts_with(b, "ply\n") || starts_with(b, "ply\r")) return "ply";
  const std::string_view text = skip_ws(b.substr(starts_with(b, "\xEF\xBB\xBF") ? 3 : 0));
  const std::string_view head = text.substr(0, 1024);
  if ((starts_with(text, "<?xml") || starts_with(text, "<COLLADA")) && head.find("COLLADA") != std::string_view::npos) return "dae";
  if (starts_with(text, "{")) return "gltf";
  if (starts_with(text, "; FBX")) return "fbx";
  const std::string hint = normalize_hint(format_hint);
  if (binary_stl(b) || (starts_with(text, "solid") && hint != "obj")) return "stl";
  for (const auto& e : supported_extensions())
    if (hint == e) return hint;
  return "";
}

absl::StatusOr<RiggedAsset> import_asset(const std::string& path, const ImportLimits& limits) {
  auto bytes = read_file(path, limits);
  if (!bytes.ok()) return bytes.status();
  const std::string format = detect_format(*bytes, path);
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  return dispatch(*bytes, format, parent.empty() ? std::string(".") : parent.string(), path, limits);
}

absl::StatusOr<RiggedAsset> import_asset_bytes(std::string_view bytes, std::string_view format_hint,
                                               const ImportLimits& limits, const std::string& source) {
  if (static_cast<std::int64_t>(bytes.size()) > limits.max_file_bytes)
    return absl::InvalidArgumentError(str_cat(source, ": ", bytes.size(), " bytes exceed the file size limit of ",
                                              limits.max_file_bytes));
  return dispatch(bytes, detect_format(bytes, format_hint), std::nullopt, source, limits);
}

}  // namespace autorig::mesh
