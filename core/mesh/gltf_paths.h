// The files a glTF names by URI: the decoding and the containment rule every reader of
// external buffers and images here follows (relative paths inside the file's directory
// only, so a hostile file cannot make the service read /etc/passwd or ../secrets).
#pragma once

#include "absl/status/statusor.h"

#include <cstdint>
#include <string>
#include <string_view>

namespace autorig::mesh {

// %XX escapes decoded (glTF URIs are RFC 3986 references).
std::string percent_decode(std::string_view s);

// A relative path that stays inside the file's directory: no scheme, drive, root or "..".
bool safe_relative(std::string_view path);

// The bytes of `rel` (already decoded) under `base_dir`, at most `max_bytes` of them.
// InvalidArgument for an unsafe path or a file over the limit, NotFound if it cannot be opened.
absl::StatusOr<std::string> read_relative_file(const std::string& base_dir, const std::string& rel,
                                               std::int64_t max_bytes, std::string_view what);

}  // namespace autorig::mesh
