#include "server/ids.h"

#include <openssl/rand.h>

#include <stdexcept>

namespace autorig::server {

std::string IdGenerator::next(std::string_view prefix, int words) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id(prefix);
  id.push_back('-');
  std::lock_guard lock(mu_);
  for (int w = 0; w < words; ++w) {
    std::uint64_t v = 0;
    if (rng_) v = rng_->next_u64();
    else if (RAND_bytes(reinterpret_cast<unsigned char*>(&v), sizeof v) != 1)
      throw std::runtime_error("IdGenerator: RAND_bytes failed");
    for (int i = 0; i < 16; ++i, v >>= 4) id.push_back(kHex[v & 15]);
  }
  return id;
}

}  // namespace autorig::server
