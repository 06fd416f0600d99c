// The artifact bytes in the data directory:
//
//   DATA/artifacts/<artifact id>     the bytes, immutable once renamed into place
//   DATA/tmp/<random>.part           an upload in progress (removed at startup)
//
// A write goes to tmp/, is fsynced, renamed into artifacts/ and the directory fsynced, so
// a crash leaves either the whole artifact or none.  The database row (job_store.h) is
// written after the rename; an orphan file without a row is harmless.
#pragma once

#include "core/io/sha256.h"

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace autorig::server {

struct WrittenFile {
  std::uint64_t bytes = 0;
  std::string sha256;  // hex
};

// One artifact being written.  Destroying it before commit() removes the partial file.
// Its max_bytes count as reserved (ArtifactFiles::reserved_bytes) until it is destroyed.
class ArtifactWriter {
 public:
  ArtifactWriter(std::filesystem::path tmp_path, std::filesystem::path final_path, int fd,
                 std::uint64_t max_bytes, std::atomic<std::uint64_t>* reserved = nullptr);
  ~ArtifactWriter();
  ArtifactWriter(const ArtifactWriter&) = delete;
  ArtifactWriter& operator=(const ArtifactWriter&) = delete;

  // ResourceExhausted past max_bytes.
  absl::Status write(std::string_view chunk);
  std::uint64_t bytes() const { return bytes_; }
  // fsync, rename into place, fsync the directory.
  absl::StatusOr<WrittenFile> commit();

 private:
  std::filesystem::path tmp_path_, final_path_;
  int fd_ = -1;
  std::uint64_t max_bytes_;
  std::atomic<std::uint64_t>* reserved_;
  std::uint64_t bytes_ = 0;
  io::Sha256 hash_;
  bool committed_ = false;
};

class ArtifactFiles {
 public:
  // Creates DATA/artifacts and DATA/tmp, and empties tmp/.
  static absl::StatusOr<std::unique_ptr<ArtifactFiles>> open(const std::filesystem::path& data_dir);

  absl::StatusOr<std::unique_ptr<ArtifactWriter>> create(const std::string& artifact_id,
                                                         std::uint64_t max_bytes);
  // The whole artifact from a byte string (small files, tests).
  absl::StatusOr<WrittenFile> write_all(const std::string& artifact_id, std::string_view bytes);

  std::filesystem::path path_of(const std::string& artifact_id) const;
  // Recomputes the checksum of a stored artifact.
  absl::StatusOr<WrittenFile> checksum(const std::string& artifact_id) const;
  // Removes a stored artifact's file; one already gone is not an error.  A download that
  // has the file open reads on to its end (POSIX unlink).
  absl::Status remove(const std::string& artifact_id);
  // The ids of the files in DATA/artifacts.
  absl::StatusOr<std::vector<std::string>> stored_ids() const;
  // The max_bytes of the uploads in progress (the storage quota counts them as used).
  std::uint64_t reserved_bytes() const { return reserved_.load(); }

 private:
  explicit ArtifactFiles(std::filesystem::path data_dir) : data_dir_(std::move(data_dir)) {}
  std::filesystem::path data_dir_;
  std::atomic<std::uint64_t> reserved_{0};
};

// A safe file name component: ids are [A-Za-z0-9._-], no leading dot.
bool is_safe_id(std::string_view id);

}  // namespace autorig::server
