#include "worker/status_text.h"
#include "worker/artifact_client.h"

#include "core/io/sha256.h"

#include <absl/strings/ascii.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <algorithm>
#include <fstream>

namespace autorig::worker {
namespace fs = std::filesystem;

std::string artifact_file_name(const std::string& artifact_id) {
  std::string out;
  for (std::size_t i = 0; i < artifact_id.size(); ++i) {
    const char c = artifact_id[i];
    const bool plain = std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || (c == '.' && i > 0);
    if (plain) out.push_back(c);
    else absl::StrAppendFormat(&out, "%%%02x", static_cast<unsigned char>(c));
  }
  return out.empty() ? "%" : out;
}

const v1::Artifact* ArtifactClient::described(const std::string& artifact_id) const {
  auto it = described_.find(artifact_id);
  return it == described_.end() ? nullptr : &it->second;
}

std::optional<v1::Artifact> ArtifactClient::describe(const std::string& artifact_id, std::uint64_t size) {
  grpc::ClientContext context;
  link_.prepare(context);
  v1::DownloadArtifactRequest request;
  request.set_artifact_id(artifact_id);
  request.set_offset(size);  // nothing left to send: the first message describes it
  auto reader = link_.stub().FetchArtifact(&context, request);
  v1::ArtifactChunk chunk;
  std::optional<v1::Artifact> artifact;
  if (reader->Read(&chunk) && chunk.has_artifact() && chunk.artifact().bytes() == size) artifact = chunk.artifact();
  context.TryCancel();
  (void)reader->Finish();
  return artifact;
}

absl::StatusOr<std::string> ArtifactClient::fetch(const std::string& artifact_id) {
  if (artifact_id.empty()) return absl::InvalidArgumentError("empty artifact id");
  std::error_code ec;
  fs::create_directories(cache_dir_, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", cache_dir_, ": ", ec.message()));
  const fs::path final_path = fs::path(cache_dir_) / artifact_file_name(artifact_id);
  // A file in place was checked when it was written; it is still this artifact if the
  // server describes the same size and sha256 (a server with a fresh data directory may
  // hand out an id again for other bytes).  One small call: the description alone.
  if (fs::is_regular_file(final_path, ec)) {
    if (std::optional<v1::Artifact> now = describe(artifact_id, fs::file_size(final_path, ec))) {
      std::ifstream sidecar(final_path.string() + ".sha256");
      std::string sha;
      sidecar >> sha;
      if (!sha.empty() && absl::AsciiStrToLower(now->sha256()) == sha) {
        described_[artifact_id] = *now;
        spdlog::info("event=artifact_cached artifact={} path={}", artifact_id, final_path.string());
        return final_path.string();
      }
    }
    spdlog::info("event=artifact_cache_stale artifact={} path={}", artifact_id, final_path.string());
    fs::remove(final_path, ec);
  }
  const fs::path part_path = final_path.string() + ".part";
  std::ofstream out(part_path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::PermissionDeniedError(absl::StrCat("cannot write ", part_path.string()));

  v1::Artifact artifact;
  bool have_header = false;
  io::Sha256 hash;
  std::uint64_t received = 0;
  Backoff backoff(std::chrono::milliseconds(100), std::chrono::milliseconds(5'000));
  const auto t0 = std::chrono::steady_clock::now();
  for (int attempt = 1;; ++attempt) {
    grpc::ClientContext context;
    link_.prepare(context, std::chrono::hours(1));
    v1::DownloadArtifactRequest request;
    request.set_artifact_id(artifact_id);
    request.set_offset(received);
    auto reader = link_.stub().FetchArtifact(&context, request);
    v1::ArtifactChunk chunk;
    absl::Status problem;
    while (reader->Read(&chunk)) {
      if (chunk.has_artifact()) {
        artifact = chunk.artifact();
        have_header = true;
        if (artifact.bytes() > max_bytes_) {
          problem = absl::ResourceExhaustedError(
              absl::StrCat("artifact ", artifact_id, " has ", artifact.bytes(), " bytes; the limit is ", max_bytes_));
          context.TryCancel();
          break;
        }
      }
      if (!have_header) {
        problem = absl::DataLossError(absl::StrCat("artifact ", artifact_id, ": first chunk without a description"));
        context.TryCancel();
        break;
      }
      if (chunk.offset() != received || received + chunk.data().size() > artifact.bytes()) {
        problem = absl::DataLossError(absl::StrCat("artifact ", artifact_id, ": chunk at ", chunk.offset(),
                                                   " of ", chunk.data().size(), " bytes; expected offset ", received));
        context.TryCancel();
        break;
      }
      out.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
      hash.update(chunk.data());
      received += chunk.data().size();
    }
    absl::Status status = from_grpc(reader->Finish());
    if (!problem.ok()) status = problem;
    if (status.ok()) break;
    if (!is_transient(status) || stop_.requested() ||
        std::chrono::steady_clock::now() - t0 > std::chrono::minutes(5)) {
      out.close();
      fs::remove(part_path, ec);
      return absl::Status(status.code(), absl::StrCat("fetch artifact ", artifact_id, ": ", status.message()));
    }
    const auto wait = backoff.next();
    spdlog::warn("event=artifact_fetch_retry artifact={} attempt={} received={} retry_in_ms={} error=\"{}\"",
                 artifact_id, attempt, received, wait.count(), status_text(status));
    stop_.wait_for(wait);
  }
  out.close();
  const std::string digest = hash.hex_digest();
  auto fail = [&](absl::Status s) {
    fs::remove(part_path, ec);
    return s;
  };
  if (!out) return fail(absl::InternalError(absl::StrCat("error writing ", part_path.string())));
  if (!have_header || received != artifact.bytes())
    return fail(absl::DataLossError(
        absl::StrCat("artifact ", artifact_id, ": received ", received, " of ", artifact.bytes(), " bytes")));
  if (!artifact.sha256().empty() && absl::AsciiStrToLower(artifact.sha256()) != digest)
    return fail(absl::DataLossError(absl::StrCat("artifact ", artifact_id, ": sha256 ", digest, " does not match ",
                                                 artifact.sha256())));
  std::ofstream(final_path.string() + ".sha256") << digest << "\n";
  fs::rename(part_path, final_path, ec);
  if (ec) return fail(absl::InternalError(absl::StrCat("rename ", part_path.string(), ": ", ec.message())));
  described_[artifact_id] = artifact;
  spdlog::info("event=artifact_fetched artifact={} name={} bytes={} sha256={}", artifact_id, artifact.name(), received,
               digest);
  return final_path.string();
}

void ArtifactClient::fit_uploads_to(std::uint64_t server_max_message_bytes) {
  // Half the limit leaves room for the header and framing; never above 1 MiB.
  if (server_max_message_bytes > 0)
    upload_chunk_ = static_cast<std::size_t>(std::clamp<std::uint64_t>(server_max_message_bytes / 2, 4096, 1 << 20));
}

absl::StatusOr<v1::Artifact> ArtifactClient::upload(const v1::JobArtifactHeader& header_in, const std::string& path) {
  const std::size_t kChunk = upload_chunk_;
  v1::JobArtifactHeader header = header_in;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
    io::Sha256 hash;
    std::string buffer(kChunk, '\0');
    std::uint64_t total = 0;
    while (in) {
      in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      const auto n = static_cast<std::size_t>(in.gcount());
      hash.update(std::string_view(buffer.data(), n));
      total += n;
    }
    header.set_total_bytes(total);
    header.set_sha256(hash.hex_digest());
  }
  v1::UploadJobArtifactResponse response;
  absl::Status status = link_.with_retry("UploadJobArtifact", stop_, std::chrono::minutes(2), [&](grpc::ClientContext& context) {
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(10));
    auto writer = link_.stub().UploadJobArtifact(&context, &response);
    v1::UploadJobArtifactRequest message;
    *message.mutable_header() = header;
    bool open = writer->Write(message);
    std::ifstream in(path, std::ios::binary);
    std::string buffer(kChunk, '\0');
    while (open && in) {
      in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      const auto n = static_cast<std::size_t>(in.gcount());
      if (n == 0) break;
      message.set_chunk(buffer.data(), n);
      open = writer->Write(message);
    }
    writer->WritesDone();
    return writer->Finish();
  });
  if (!status.ok()) return status;
  spdlog::info("event=artifact_uploaded lease={} artifact={} kind={} name={} bytes={} epoch={} step={} best={}",
               header.lease_id(), response.artifact().id(), header.kind(), header.name(), header.total_bytes(),
               header.epoch(), header.step(), header.best());
  return response.artifact();
}

}  // namespace autorig::worker
