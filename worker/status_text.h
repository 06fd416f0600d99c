// absl::Status messages for spdlog/fmt (Debian's absl has its own string_view type).
#pragma once

#include <absl/status/status.h>

#include <string_view>

namespace autorig::worker {

inline std::string_view status_text(const absl::Status& s) { return {s.message().data(), s.message().size()}; }

}  // namespace autorig::worker
