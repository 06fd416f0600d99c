// JSON from outside the process (train configs, config_json of a job, checkpoint headers,
// server config files) parsed within explicit limits.  nlohmann::json recurses on nesting
// when it copies, compares and prints a value, so 100,000 nested lists in a 200 kB file
// overflow the stack of whoever touches the result; the depth is checked on the text first.
#pragma once

#include <absl/status/statusor.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <type_traits>
#include <utility>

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

// `j` into `out` only when the value fits its type; false (and `out` unchanged) otherwise.
// nlohmann's get_to casts any number, and true/false, to any arithmetic type: 1e300 into an
// int is undefined behaviour, 4294967297 becomes 1, -1 a uint64 of 2^64 - 1, 2.5 becomes 2.
// Here an integral `out` takes an integer, or a float with an integral value, within its
// range; a floating-point `out` any number within its range; a bool only true or false; any
// other type goes through get_to (which throws nlohmann::json::exception on a mismatch).
template <class T>
bool get_exact(const nlohmann::json& j, T& out) {
  if constexpr (std::is_same_v<T, bool>) {
    if (!j.is_boolean()) return false;
    out = j.get<bool>();
  } else if constexpr (std::is_integral_v<T>) {
    using Limits = std::numeric_limits<T>;
    if (j.is_number_unsigned()) {
      const std::uint64_t u = j.get<std::uint64_t>();
      if (!std::in_range<T>(u)) return false;
      out = static_cast<T>(u);
    } else if (j.is_number_integer()) {
      const std::int64_t i = j.get<std::int64_t>();
      if (!std::in_range<T>(i)) return false;
      out = static_cast<T>(i);
    } else if (j.is_number_float()) {
      const double d = j.get<double>();
      const double past_max = std::ldexp(1.0, Limits::digits);  // 2^31, 2^63, 2^64: exact in a double
      if (d != std::trunc(d) || d >= past_max || d < (Limits::is_signed ? -past_max : 0.0)) return false;
      out = static_cast<T>(d);
    } else {
      return false;
    }
  } else if constexpr (std::is_floating_point_v<T>) {
    if (!j.is_number()) return false;
    const double d = j.get<double>();
    if (std::isfinite(d) && std::abs(d) > static_cast<double>(std::numeric_limits<T>::max())) return false;
    out = static_cast<T>(d);
  } else {
    j.get_to(out);
  }
  return true;
}

}  // namespace autorig::io
