// Artifacts over the WorkerService: FetchArtifact into a local cache (once per id, resumed
// from the bytes already received after a transient failure, sha256 checked before the file
// is renamed into place) and UploadJobArtifact of a file (header with sha256, then chunks).
#pragma once

#include "worker/model_cache.h"
#include "worker/server_link.h"

#include <absl/status/statusor.h>

#include <map>
#include <optional>
#include <string>

namespace autorig::worker {

class ArtifactClient final : public ArtifactFetcher {
 public:
  // A cached file is reused when the server still describes the same size and sha256
  // (one FetchArtifact at offset = size, which carries the description and no data).
  // Files land in `cache_dir`/<artifact id>.
  ArtifactClient(ServerLink& link, std::string cache_dir, const StopFlag& stop,
                 std::uint64_t max_artifact_bytes = 8ull << 30)
      : link_(link), cache_dir_(std::move(cache_dir)), stop_(stop), max_bytes_(max_artifact_bytes) {}

  absl::StatusOr<std::string> fetch(const std::string& artifact_id) override;
  // What the server said the artifact is (name, sha256), for artifacts fetched by this client.
  const v1::Artifact* described(const std::string& artifact_id) const;

  absl::StatusOr<v1::Artifact> upload(const v1::JobArtifactHeader& header_without_size, const std::string& path);
  // Upload chunks stay well inside the server's message limit (Register tells it).
  void fit_uploads_to(std::uint64_t server_max_message_bytes);

 private:
  std::optional<v1::Artifact> describe(const std::string& artifact_id, std::uint64_t size);

  ServerLink& link_;
  std::string cache_dir_;
  const StopFlag& stop_;
  std::uint64_t max_bytes_;
  std::size_t upload_chunk_ = 1 << 20;
  std::map<std::string, v1::Artifact> described_;
};

// An artifact id as a file name: [A-Za-z0-9._-] kept, anything else (and a leading dot) hex.
std::string artifact_file_name(const std::string& artifact_id);

}  // namespace autorig::worker
