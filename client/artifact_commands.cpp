#include "client/artifact_commands.h"

#include "client/job_watch.h"
#include "core/io/sha256.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

namespace autorig::client {
namespace {

std::string sha256_file(const std::string& path) {
  absl::StatusOr<std::string> digest = io::sha256_file(path);
  if (!digest.ok()) throw CommandError(exit_code::kFailure, std::string(digest.status().message()));
  return *digest;
}

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

constexpr std::size_t kChunkBytes = 1 << 20;  // well under gRPC's default 4 MB message limit
constexpr std::size_t kSmallChunkBytes = 32 << 10;  // under the smallest max_message_bytes (64 KiB)

bool retryable_stream(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::INTERNAL ||
         code == grpc::StatusCode::UNKNOWN || code == grpc::StatusCode::ABORTED ||
         code == grpc::StatusCode::CANCELLED;
}

void print_artifact(const v1::Artifact& a) {
  std::printf("%s  %-10s %-28s %12llu bytes  sha256 %s\n", a.id().c_str(), a.kind().c_str(), a.name().c_str(),
              static_cast<unsigned long long>(a.bytes()), a.sha256().c_str());
}

}  // namespace

namespace {

// One UploadDataset stream of the file in chunks of `chunk_bytes`.
grpc::Status upload_once(ServiceClient& client, const std::string& path, const std::string& name, std::uint64_t size,
                         const std::string& digest, std::size_t chunk_bytes, v1::UploadDatasetResponse& response) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw CommandError(exit_code::kFailure, path + ": cannot open");
  auto ctx = client.context(0);
  auto writer = client.stub().UploadDataset(ctx.get(), &response);
  v1::UploadDatasetRequest header;
  header.mutable_header()->set_name(name.empty() ? fs::path(path).filename().string() : name);
  header.mutable_header()->set_total_bytes(size);
  header.mutable_header()->set_sha256(digest);
  bool open = writer->Write(header);
  std::string buf(chunk_bytes, '\0');
  while (open && f) {
    f.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto n = static_cast<std::size_t>(f.gcount());
    if (n == 0) break;
    v1::UploadDatasetRequest chunk;
    chunk.set_chunk(buf.data(), n);
    open = writer->Write(chunk);  // false: the server ended the call (its status says why)
  }
  writer->WritesDone();
  return writer->Finish();
}

}  // namespace

v1::Artifact upload_dataset(ServiceClient& client, const std::string& path, const std::string& name) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw CommandError(exit_code::kNotFound, path + ": " + ec.message());
  const std::string digest = sha256_file(path);  // first pass: the header carries it
  v1::UploadDatasetResponse response;
  grpc::Status status = upload_once(client, path, name, size, digest, kChunkBytes, response);
  // A server whose max_message_bytes is below our chunk (it may be as low as 64 KiB) refuses
  // the first chunk; the whole upload then goes again in chunks that fit any server.
  if (is_message_size_refusal(status)) {
    spdlog::info("event=upload_retry file={} chunk_bytes={} reason=\"the server's message limit\"", path, kSmallChunkBytes);
    response.Clear();
    status = upload_once(client, path, name, size, digest, kSmallChunkBytes, response);
  }
  client.check(status, "UploadDataset " + path);
  spdlog::info("event=uploaded file={} bytes={} artifact={}", path, size, response.artifact().id());
  return response.artifact();
}

v1::Artifact download_artifact(ServiceClient& client, const std::string& artifact_id, const std::string& path,
                               bool resume) {
  const std::string part = path + ".part";
  std::error_code ec;
  if (fs::path(path).has_parent_path()) fs::create_directories(fs::path(path).parent_path());
  std::uint64_t offset = 0;
  if (resume && fs::exists(part, ec)) offset = fs::file_size(part, ec);
  else fs::remove(part, ec);
  if (offset) spdlog::info("event=download_resume artifact={} offset={}", artifact_id, offset);

  v1::Artifact artifact;
  bool have_artifact = false;
  int retries = 0;
  for (;;) {
    v1::DownloadArtifactRequest request;
    request.set_artifact_id(artifact_id);
    request.set_offset(offset);
    auto ctx = client.context(0);
    auto reader = client.stub().DownloadArtifact(ctx.get(), request);
    std::ofstream out(part, std::ios::binary | std::ios::app);
    if (!out) throw CommandError(exit_code::kFailure, part + ": cannot write");
    v1::ArtifactChunk chunk;
    bool restart = false;
    while (reader->Read(&chunk)) {
      if (chunk.has_artifact()) {
        artifact = chunk.artifact();
        have_artifact = true;
        if (offset > artifact.bytes()) {  // a stale .part of something else: start over
          restart = true;
          ctx->TryCancel();
          break;
        }
      }
      if (chunk.data().empty()) continue;
      if (chunk.offset() != offset)
        throw CommandError(exit_code::kFailure, "DownloadArtifact " + artifact_id + ": chunk at offset " +
                                                    std::to_string(chunk.offset()) + ", expected " +
                                                    std::to_string(offset));
      out.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
      if (!out) throw CommandError(exit_code::kFailure, part + ": write error");
      offset += chunk.data().size();
      retries = 0;
    }
    out.close();
    const grpc::Status status = reader->Finish();
    if (restart) {
      fs::remove(part, ec);
      offset = 0;
      continue;
    }
    if (status.ok()) break;
    if (!retryable_stream(status.error_code()) || ++retries > 5) client.check(status, "DownloadArtifact " + artifact_id);
    spdlog::info("event=download_reconnect artifact={} offset={} code={}", artifact_id, offset,
                 status_code_name(status.error_code()));
    std::this_thread::sleep_for(std::chrono::milliseconds(100 << (retries - 1)));
  }
  if (!have_artifact)
    throw CommandError(exit_code::kFailure, "DownloadArtifact " + artifact_id + ": the stream carried no description");
  if (offset != artifact.bytes())
    throw CommandError(exit_code::kFailure, "DownloadArtifact " + artifact_id + ": got " + std::to_string(offset) +
                                                " bytes, the artifact has " + std::to_string(artifact.bytes()));
  if (!artifact.sha256().empty()) {
    const std::string got = sha256_file(part);
    if (got != artifact.sha256()) {
      fs::remove(part, ec);
      throw CommandError(exit_code::kFailure, "DownloadArtifact " + artifact_id + ": sha256 " + got +
                                                  " does not match the artifact's " + artifact.sha256() +
                                                  " (the partial file was removed; run again)");
    }
  }
  fs::rename(part, path, ec);
  if (ec) throw CommandError(exit_code::kFailure, path + ": " + ec.message());
  return artifact;
}

int run_upload(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  std::string file, name;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--name" && i + 1 < args.size()) name = args[++i];
    else if (!args[i].empty() && args[i][0] == '-') throw std::invalid_argument("unknown option " + args[i]);
    else if (file.empty()) file = args[i];
    else throw std::invalid_argument("one FILE, got a second: " + args[i]);
  }
  if (file.empty()) throw std::invalid_argument("FILE is required");
  ServiceClient client(conn);
  const v1::Artifact a = upload_dataset(client, file, name);
  if (conn.json) std::printf("%s\n", to_json_line(a).c_str());
  else print_artifact(a);
  return exit_code::kOk;
}

int run_download(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  std::string id, out;
  bool resume = true;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if ((args[i] == "-o" || args[i] == "--out") && i + 1 < args.size()) out = args[++i];
    else if (args[i] == "--no-resume") resume = false;
    else if (!args[i].empty() && args[i][0] == '-') throw std::invalid_argument("unknown option " + args[i]);
    else if (id.empty()) id = args[i];
    else throw std::invalid_argument("one ARTIFACT, got a second: " + args[i]);
  }
  if (id.empty() || out.empty()) throw std::invalid_argument("usage: download ARTIFACT -o FILE");
  ServiceClient client(conn);
  const v1::Artifact a = download_artifact(client, id, out, resume);
  if (conn.json) {
    std::printf("%s\n", nlohmann::json{{"artifact", nlohmann::json::parse(to_json_line(a))}, {"path", out}}.dump().c_str());
  } else {
    std::printf("downloaded %s (%s, %llu bytes, sha256 ok) to %s\n", a.id().c_str(), a.name().c_str(),
                static_cast<unsigned long long>(a.bytes()), out.c_str());
  }
  return exit_code::kOk;
}

int run_models(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  std::string skeleton, skin;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--set-skeleton" && i + 1 < args.size()) skeleton = args[++i];
    else if (args[i] == "--set-skin" && i + 1 < args.size()) skin = args[++i];
    else throw std::invalid_argument("unknown option " + args[i] + " (models [--local] [--set-skeleton ID] [--set-skin ID])");
  }
  ServiceClient client(conn);
  if (!skeleton.empty() || !skin.empty()) {
    v1::SetServingModelRequest request;
    request.set_skeleton_model_id(skeleton);
    request.set_skin_model_id(skin);
    v1::SetServingModelResponse response;
    auto ctx = client.context();
    client.check(client.stub().SetServingModel(ctx.get(), request, &response), "SetServingModel");
    if (conn.json) std::printf("%s\n", to_json_line(response).c_str());
    else
      std::printf("serving skeleton %s, skin %s\n", response.serving().skeleton_model_id().c_str(),
                  response.serving().skin_model_id().c_str());
    return exit_code::kOk;
  }
  v1::ListModelsResponse response;
  auto ctx = client.context();
  client.check(client.stub().ListModels(ctx.get(), v1::ListModelsRequest(), &response), "ListModels");
  if (conn.json) {
    std::printf("%s\n", to_json_line(response).c_str());
    return exit_code::kOk;
  }
  std::printf("%-3s %-40s %-9s %-24s %s\n", "", "ID", "KIND", "MODEL", "METRICS");
  for (const auto& m : response.models()) {
    std::string metrics;
    char buf[64];
    for (const auto& [k, v] : m.metrics()) {
      std::snprintf(buf, sizeof buf, "%s%s=%.4g", metrics.empty() ? "" : " ", k.c_str(), v);
      metrics += buf;
    }
    std::printf("%-3s %-40s %-9s %-24s %s\n", m.serving() ? "*" : "", m.id().c_str(), m.kind().c_str(),
                m.model().c_str(), metrics.c_str());
  }
  return exit_code::kOk;
}

int run_delete_artifact(const std::vector<std::string>& raw) {
  std::vector<std::string> args = raw;
  const ConnectionOptions conn = take_connection_options(args);
  if (args.size() != 1 || args[0].empty() || args[0][0] == '-')
    throw std::invalid_argument("usage: delete-artifact ARTIFACT");
  ServiceClient client(conn);
  v1::DeleteArtifactRequest request;
  request.set_artifact_id(args[0]);
  v1::DeleteArtifactResponse response;
  auto ctx = client.context();
  client.check(client.stub().DeleteArtifact(ctx.get(), request, &response), "DeleteArtifact " + args[0]);
  if (conn.json) std::printf("%s\n", to_json_line(response).c_str());
  else std::printf("artifact %s deleted: %llu bytes\n", args[0].c_str(), static_cast<unsigned long long>(response.freed_bytes()));
  return exit_code::kOk;
}

}  // namespace autorig::client
