// Random identifiers ("job-3f9c…"): unguessable enough to serve as lease fencing tokens,
// from a seeded generator so tests are reproducible (production seeds from the OS).
#pragma once

#include "core/nn/rng.h"

#include <cstdint>
#include <mutex>
#include <string>
#include <string_view>

namespace autorig::server {

class IdGenerator {
 public:
  explicit IdGenerator(std::uint64_t seed) : rng_(seed) {}

  // prefix + "-" + 2·words·8 hex digits.
  std::string next(std::string_view prefix, int words = 1);

 private:
  std::mutex mu_;
  nn::Rng rng_;
};

// A seed from std::random_device, for production.
std::uint64_t random_seed();

}  // namespace autorig::server
