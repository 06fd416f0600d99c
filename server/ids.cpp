#include "server/ids.h"

#include <random>

namespace autorig::server {

std::string IdGenerator::next(std::string_view prefix, int words) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id(prefix);
  id.push_back('-');
  std::lock_guard lock(mu_);
  for (int w = 0; w < words; ++w) {
    std::uint64_t v = rng_.next_u64();
    for (int i = 0; i < 16; ++i, v >>= 4) id.push_back(kHex[v & 15]);
  }
  return id;
}

std::uint64_t random_seed() {
  std::random_device device;
  return (static_cast<std::uint64_t>(device()) << 32) ^ device();
}

}  // namespace autorig::server
