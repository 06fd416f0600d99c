// Random identifiers ("job-3f9c…").  Lease ids are fencing tokens and request ids name
// other users' work, so production ids come from OpenSSL's CSPRNG (RAND_bytes); a seeded
// generator (xoshiro256**, predictable) exists for reproducible tests only.
#pragma once

#include "core/nn/rng.h"

#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

namespace autorig::server {

class IdGenerator {
 public:
  // Ids from RAND_bytes: unguessable.
  IdGenerator() = default;
  // Reproducible ids for tests (ServerOptions::seed ≠ 0): guessable, never for production.
  explicit IdGenerator(std::uint64_t seed) : rng_(seed) {}

  // prefix + "-" + 16·words hex digits (64 random bits a word).  Throws std::runtime_error
  // if the CSPRNG fails (no entropy): an id must never be weak.
  std::string next(std::string_view prefix, int words = 1);

 private:
  std::mutex mu_;
  std::optional<nn::Rng> rng_;
};

}  // namespace autorig::server
