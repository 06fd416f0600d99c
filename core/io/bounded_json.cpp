#include "core/io/bounded_json.h"

#include <absl/strings/str_cat.h>

#include <string>

namespace autorig::io {

absl::Status check_json_depth(std::string_view text, int max_depth, std::string_view what) {
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char ch = text[i];
    if (in_string) {
      if (ch == '\\') ++i;
      else if (ch == '"') in_string = false;
      continue;
    }
    if (ch == '"') in_string = true;
    else if (ch == '{' || ch == '[') {
      if (++depth > max_depth)
        return absl::InvalidArgumentError(absl::StrCat(std::string(what), ": JSON nests deeper than ", max_depth, " levels at byte ", i));
    } else if (ch == '}' || ch == ']') {
      --depth;
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<nlohmann::json> parse_bounded_json(std::string_view text, std::string_view what,
                                                  const JsonLimits& limits) {
  if (static_cast<std::int64_t>(text.size()) > limits.max_bytes)
    return absl::InvalidArgumentError(
        absl::StrCat(std::string(what), ": ", text.size(), " bytes of JSON, more than the limit of ", limits.max_bytes));
  if (absl::Status st = check_json_depth(text, limits.max_depth, what); !st.ok()) return st;
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(std::string(what), ": not JSON: ", e.what()));
  }
}

}  // namespace autorig::io
