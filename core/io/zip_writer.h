// Zip archives, written: the npz files (core/io/npz_writer.h) and the result archives of
// batch-prediction jobs.
//
// Members are stored, or deflated (raw deflate through zlib) when that is smaller.  CRC-32
// by zlib.  Timestamps are fixed (1980-01-01 00:00) and members keep the order they were
// added in, so equal content gives equal bytes.  No zip64: a member or archive at or above
// 4 GiB is refused.  Member names are checked on add (check_zip_member_name), so an archive
// written here never unpacks outside its directory.
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#include <cstddef>
#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace autorig::io {

enum class ZipCompression { kStored, kDeflated };

// InvalidArgument unless `name` is a relative path of non-empty components separated by
// '/': not empty, no leading '/', no backslash, no "." or ".." component, no NUL, no
// trailing '/', at most 65535 bytes.
absl::Status check_zip_member_name(std::string_view name);

class ZipWriter {
 public:
  explicit ZipWriter(ZipCompression compression = ZipCompression::kStored) : compression_(compression) {}

  // Adds a member.  InvalidArgument for a bad name (above) or a name already added.
  absl::Status add(std::string_view name, std::string bytes);
  bool contains(std::string_view name) const;
  std::size_t size() const { return members_.size(); }

  // The archive.  InvalidArgument if a member or the archive would need zip64.
  absl::StatusOr<std::string> finish() const;
  // Streams the archive to a file (no copy of it in memory).
  absl::Status save(const std::string& path) const;

 private:
  absl::Status write_to(const std::function<void(std::string_view)>& sink) const;

  ZipCompression compression_;
  std::vector<std::pair<std::string, std::string>> members_;  // (name, bytes), in order
};

}  // namespace autorig::io
