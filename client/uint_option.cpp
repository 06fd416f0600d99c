#include "client/uint_option.h"

#include <stdexcept>

namespace autorig::client {

std::uint64_t parse_uint_option(const std::string& flag, const std::string& v, std::uint64_t max) {
  std::size_t used = 0;
  unsigned long long x = 0;
  try {
    x = std::stoull(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size() || v[0] == '-' || x > max)
    throw std::invalid_argument(flag + " wants an integer in [0, " + std::to_string(max) + "], got \"" + v + "\"");
  return x;
}

}  // namespace autorig::client
