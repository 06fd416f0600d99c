// A command-line integer option value, shared by rigctl's commands and rig-loadgen.
#pragma once

#include <cstdint>
#include <string>

namespace autorig::client {

// A non-negative integer option value ≤ max; throws std::invalid_argument naming `flag`.
std::uint64_t parse_uint_option(const std::string& flag, const std::string& value, std::uint64_t max);

}  // namespace autorig::client
