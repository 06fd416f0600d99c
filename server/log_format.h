// Lets spdlog/fmt print absl::string_view (absl::Status::message()): Debian's abseil keeps
// its own string_view type rather than std::string_view.
#pragma once

#include <absl/strings/string_view.h>
#include <fmt/format.h>

template <>
struct fmt::formatter<absl::string_view> : fmt::formatter<fmt::string_view> {
  template <class Context>
  auto format(absl::string_view s, Context& ctx) const {
    return fmt::formatter<fmt::string_view>::format(fmt::string_view(s.data(), s.size()), ctx);
  }
};
