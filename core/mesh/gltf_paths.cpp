#include "core/mesh/gltf_paths.h"

#include "core/mesh/str_cat.h"

#include <charconv>
#include <filesystem>
#include <fstream>

namespace autorig::mesh {

std::string percent_decode(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    unsigned v = 0;
    if (s[i] == '%' && i + 2 < s.size() &&
        std::from_chars(s.data() + i + 1, s.data() + i + 3, v, 16).ptr == s.data() + i + 3) {
      out.push_back(static_cast<char>(v));
      i += 2;
    } else {
      out.push_back(s[i]);
    }
  }
  return out;
}

bool safe_relative(std::string_view p) {
  if (p.empty() || p.front() == '/' || p.find_first_of(std::string_view("\\:\0", 3)) != std::string_view::npos)
    return false;
  for (const auto& part : std::filesystem::path(std::string(p)))
    if (part == "..") return false;
  return true;
}

absl::StatusOr<std::string> read_relative_file(const std::string& base_dir, const std::string& rel,
                                               std::int64_t max_bytes, std::string_view what) {
  if (!safe_relative(rel))
    return absl::InvalidArgumentError(str_cat(what, ": \"", rel, "\" is not a relative path inside the file's directory"));
  const std::filesystem::path path = std::filesystem::path(base_dir) / rel;
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return absl::NotFoundError(str_cat(what, ": cannot open \"", path.string(), "\""));
  const std::streamoff size = in.tellg();
  if (size < 0) return absl::InvalidArgumentError(str_cat(what, ": cannot read \"", path.string(), "\""));
  if (size > max_bytes)
    return absl::InvalidArgumentError(str_cat(what, ": \"", rel, "\" has ", size, " bytes, over the limit of ", max_bytes));
  std::string data(static_cast<std::size_t>(size), '\0');
  in.seekg(0);
  if (!in.read(data.data(), static_cast<std::streamsize>(data.size())))
    return absl::InvalidArgumentError(str_cat(what, ": \"", rel, "\": read failed"));
  return data;
}

}  // namespace autorig::mesh
