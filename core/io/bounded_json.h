// JSON from outside the process (train configs, config_json of a job, checkpoint headers,
// server config files) parsed within explicit limits.  nlohmann::json recurses on nesting
// when it copies, compares and prints a value, so 100,000 nested lists in a 200 kB file
// overflow the stack of whoever touches the result; the depth is checked on the text first.
#pragma once

#include <absl/status/statusor.h>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string_view>

namespace autorig::io {

struct JsonLimits {
  int max_depth = 32;                    // arrays/objects inside each other
  std::int64_t max_bytes = 4ll << 20;    // the text
};

// InvalidArgument "<what>: JSON nests deeper than N levels at byte B" when arrays/objects
// nest deeper than `max_depth` (brackets inside strings do not count).
absl::Status check_json_depth(std::string_view text, int max_depth, std::string_view what);

// The parsed value, or InvalidArgument naming `what`: larger than max_bytes, nested deeper
// than max_depth, or not JSON (with the parser's position).
absl::StatusOr<nlohmann::json> parse_bounded_json(std::string_view text, std::string_view what,
                                                  const JsonLimits& limits = {});

}  // namespace autorig::io
