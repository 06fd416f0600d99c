#include "server/artifact_files.h"

#include <absl/strings/str_cat.h>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>

namespace autorig::server {
namespace fs = std::filesystem;
namespace {

absl::Status errno_error(const std::string& what, const fs::path& path) {
  return absl::InternalError(absl::StrCat(what, " ", path.string(), ": ", std::strerror(errno)));
}

absl::Status fsync_dir(const fs::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) return errno_error("open directory", dir);
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return errno_error("fsync directory", dir);
  return absl::OkStatus();
}

}  // namespace

bool is_safe_id(std::string_view id) {
  if (id.empty() || id.size() > 200 || id.front() == '.') return false;
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_' || c == '.';
    if (!ok) return false;
  }
  return true;
}

ArtifactWriter::ArtifactWriter(fs::path tmp_path, fs::path final_path, int fd, std::uint64_t max_bytes,
                               std::atomic<std::uint64_t>* reserved)
    : tmp_path_(std::move(tmp_path)), final_path_(std::move(final_path)), fd_(fd), max_bytes_(max_bytes),
      reserved_(reserved) {
  if (reserved_ != nullptr) *reserved_ += max_bytes_;
}

ArtifactWriter::~ArtifactWriter() {
  if (reserved_ != nullptr) *reserved_ -= max_bytes_;
  if (fd_ >= 0) ::close(fd_);
  if (!committed_) {
    std::error_code ec;
    fs::remove(tmp_path_, ec);
  }
}

absl::Status ArtifactWriter::write(std::string_view chunk) {
  if (committed_ || fd_ < 0) return absl::FailedPreconditionError("artifact writer already closed");
  if (bytes_ + chunk.size() > max_bytes_)
    return absl::ResourceExhaustedError(
        absl::StrCat("artifact exceeds the limit of ", max_bytes_, " bytes (max_upload_bytes)"));
  const char* p = chunk.data();
  std::size_t left = chunk.size();
  while (left > 0) {
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno_error("write", tmp_path_);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  hash_.update(chunk);
  bytes_ += chunk.size();
  return absl::OkStatus();
}

absl::StatusOr<WrittenFile> ArtifactWriter::commit() {
  if (committed_ || fd_ < 0) return absl::FailedPreconditionError("artifact writer already closed");
  if (::fsync(fd_) != 0) return errno_error("fsync", tmp_path_);
  ::close(fd_);
  fd_ = -1;
  if (::rename(tmp_path_.c_str(), final_path_.c_str()) != 0) return errno_error("rename to", final_path_);
  committed_ = true;
  if (absl::Status s = fsync_dir(final_path_.parent_path()); !s.ok()) return s;
  return WrittenFile{bytes_, hash_.hex_digest()};
}

absl::StatusOr<std::unique_ptr<ArtifactFiles>> ArtifactFiles::open(const fs::path& data_dir) {
  std::error_code ec;
  fs::create_directories(data_dir / "artifacts", ec);
  if (ec) return absl::InternalError(absl::StrCat("create ", (data_dir / "artifacts").string(), ": ", ec.message()));
  fs::create_directories(data_dir / "tmp", ec);
  if (ec) return absl::InternalError(absl::StrCat("create ", (data_dir / "tmp").string(), ": ", ec.message()));
  for (const auto& entry : fs::directory_iterator(data_dir / "tmp", ec)) fs::remove_all(entry.path(), ec);
  return std::unique_ptr<ArtifactFiles>(new ArtifactFiles(data_dir));
}

fs::path ArtifactFiles::path_of(const std::string& artifact_id) const {
  return data_dir_ / "artifacts" / artifact_id;
}

absl::StatusOr<std::unique_ptr<ArtifactWriter>> ArtifactFiles::create(const std::string& artifact_id,
                                                                      std::uint64_t max_bytes) {
  if (!is_safe_id(artifact_id)) return absl::InvalidArgumentError(absl::StrCat("bad artifact id '", artifact_id, "'"));
  static std::atomic<std::uint64_t> counter{0};
  const fs::path tmp = data_dir_ / "tmp" / absl::StrCat(artifact_id, ".", ::getpid(), ".", counter++, ".part");
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return errno_error("create", tmp);
  return std::make_unique<ArtifactWriter>(tmp, path_of(artifact_id), fd, max_bytes, &reserved_);
}

absl::StatusOr<WrittenFile> ArtifactFiles::write_all(const std::string& artifact_id, std::string_view bytes) {
  auto writer = create(artifact_id, bytes.size());
  if (!writer.ok()) return writer.status();
  if (absl::Status s = (*writer)->write(bytes); !s.ok()) return s;
  return (*writer)->commit();
}

absl::StatusOr<WrittenFile> ArtifactFiles::checksum(const std::string& artifact_id) const {
  std::ifstream in(path_of(artifact_id), std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("artifact file ", artifact_id, " is missing"));
  io::Sha256 hash;
  WrittenFile result;
  std::string buffer(1 << 16, '\0');
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const auto n = static_cast<std::size_t>(in.gcount());
    hash.update(std::string_view(buffer.data(), n));
    result.bytes += n;
  }
  result.sha256 = hash.hex_digest();
  return result;
}

absl::Status ArtifactFiles::remove(const std::string& artifact_id) {
  if (!is_safe_id(artifact_id)) return absl::InvalidArgumentError(absl::StrCat("bad artifact id '", artifact_id, "'"));
  std::error_code ec;
  fs::remove(path_of(artifact_id), ec);
  if (ec) return absl::InternalError(absl::StrCat("remove ", path_of(artifact_id).string(), ": ", ec.message()));
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> ArtifactFiles::stored_ids() const {
  std::error_code ec;
  std::vector<std::string> ids;
  for (const auto& entry : fs::directory_iterator(data_dir_ / "artifacts", ec)) ids.push_back(entry.path().filename());
  if (ec) return absl::InternalError(absl::StrCat("list ", (data_dir_ / "artifacts").string(), ": ", ec.message()));
  return ids;
}

}  // namespace autorig::server
