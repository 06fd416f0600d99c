// SHA-256 (OpenSSL's EVP interface), hex digests in lowercase: the checksum of every
// artifact (Artifact.sha256, DatasetHeader.sha256) on the server, the worker and the client.
#pragma once

#include <absl/status/statusor.h>

#include <memory>
#include <string>
#include <string_view>

namespace autorig::io {

class Sha256 {
 public:
  Sha256();  // throws std::runtime_error if OpenSSL cannot set up the digest
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;

  void update(std::string_view bytes);
  std::string hex_digest();  // finishes the hash; the object is then spent

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

std::string sha256_hex(std::string_view bytes);
// The digest of a file, read in 1 MiB pieces; NotFound / DataLoss naming the file.
absl::StatusOr<std::string> sha256_file(const std::string& path);
// 64 lowercase or uppercase hex digits.
bool is_sha256_hex(std::string_view text);

}  // namespace autorig::io
