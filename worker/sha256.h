// Incremental SHA-256 (OpenSSL EVP); hex digests are lowercase.
#pragma once

#include <memory>
#include <string>
#include <string_view>

namespace autorig::worker {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(std::string_view bytes);
  std::string hex_digest();  // finishes the hash

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

std::string sha256_hex(std::string_view bytes);

}  // namespace autorig::worker
