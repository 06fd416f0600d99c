#include "server/artifact_streams.h"

#include "server/grpc_status.h"
#include "server/status_macros.h"

#include <absl/strings/ascii.h>
#include <absl/strings/str_cat.h>
#include "server/log_format.h"

#include <spdlog/spdlog.h>

#include <fstream>

namespace autorig::server {
namespace v1 = ::autorig::v1;
namespace {

absl::Status check_name(const std::string& name, const std::string& field) {
  if (name.empty()) return absl::InvalidArgumentError(absl::StrCat(field, " is empty"));
  if (name.size() > 255) return absl::InvalidArgumentError(absl::StrCat(field, " is longer than 255 bytes"));
  return absl::OkStatus();
}

// The shared shape of both uploads; subclasses check the header and record the result.
template <class Request, class Response>
class UploadReactor : public grpc::ServerReadReactor<Request> {
 public:
  UploadReactor(ServiceContext ctx, grpc::CallbackServerContext* context, Response* response)
      : ctx_(ctx), context_(context), response_(response) {}

  void begin(const absl::Status& auth) {
    if (!auth.ok()) {
      fail(auth);
      return;
    }
    // A silent client is cancelled (the pending read then ends, and complete() finishes).
    // The id is chosen now, so the timer's thread only reads it.
    artifact_id_ = ctx_.ids.next("art");
    const auto idle = std::chrono::milliseconds(ctx_.config.upload_idle_timeout_ms);
    timer_id_ = ctx_.stream_timer.add(idle, [this, idle] {
      spdlog::warn("event=upload_idle_timeout artifact={} idle_ms={} bytes={}", artifact_id_, idle.count(),
                   received_.load());
      context_->TryCancel();
    });
    this->StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {
      complete();
      return;
    }
    ctx_.stream_timer.touch(timer_id_);
    absl::Status status = absl::OkStatus();
    if (!writer_) {
      if (!request_.has_header()) {
        status = absl::InvalidArgumentError("the first message must carry the header");
      } else {
        status = on_header(request_);
      }
    } else if (request_.has_header()) {
      status = absl::InvalidArgumentError("the header may be sent only once, first");
    } else {
      const std::string& chunk = request_.chunk();
      if (writer_->bytes() + chunk.size() > expected_bytes_)
        status = absl::InvalidArgumentError(
            absl::StrCat("more bytes than the header's total_bytes (", expected_bytes_, ")"));
      else
        status = writer_->write(chunk);
      if (status.ok()) {
        ctx_.metrics.uploaded(chunk.size());
        received_ += chunk.size();
      }
    }
    if (!status.ok()) {
      fail(status);
      return;
    }
    this->StartRead(&request_);
  }

  void OnDone() override {
    ctx_.stream_timer.remove(timer_id_);
    delete this;
  }

 protected:
  // Validates the header, sets expected_bytes_ / expected_sha256_ and calls open_writer().
  virtual absl::Status on_header(const Request& request) = 0;
  // Records the committed file; the artifact goes into the response.
  virtual absl::StatusOr<v1::Artifact> on_committed(const WrittenFile& file) = 0;

  absl::Status open_writer(std::uint64_t total_bytes) {
    if (total_bytes > static_cast<std::uint64_t>(ctx_.config.max_upload_bytes))
      return absl::ResourceExhaustedError(absl::StrCat("upload of ", total_bytes, " bytes exceeds the limit of ",
                                                       ctx_.config.max_upload_bytes, " bytes (max_upload_bytes)"));
    AR_RETURN_IF_ERROR(ctx_.retention.admit_upload(total_bytes));
    expected_bytes_ = total_bytes;
    AR_ASSIGN_OR_RETURN(writer_, ctx_.files.create(artifact_id_, total_bytes));
    return absl::OkStatus();
  }

  ServiceContext ctx_;
  grpc::CallbackServerContext* context_;
  std::string artifact_id_;
  std::uint64_t expected_bytes_ = 0;
  std::string expected_sha256_;

 private:
  // Every Finish goes through here or complete(): the idle timer is off first, so it cannot
  // cancel a call whose status is already decided.
  void finish(const grpc::Status& status) {
    ctx_.stream_timer.remove(timer_id_);
    this->Finish(status);
  }

  void fail(const absl::Status& status) {
    writer_.reset();
    spdlog::warn("event=upload_failed artifact={} code={} error=\"{}\"", artifact_id_, static_cast<int>(status.code()),
                 status.message());
    finish(to_grpc(status));
  }

  void complete() {
    if (context_->IsCancelled()) {
      writer_.reset();
      finish(grpc::Status::CANCELLED);
      return;
    }
    if (!writer_) {
      fail(absl::InvalidArgumentError("the stream ended before a header"));
      return;
    }
    if (writer_->bytes() != expected_bytes_) {
      fail(absl::InvalidArgumentError(
          absl::StrCat("received ", writer_->bytes(), " of the header's ", expected_bytes_, " bytes")));
      return;
    }
    absl::StatusOr<WrittenFile> file = writer_->commit();
    writer_.reset();
    if (!file.ok()) {
      fail(file.status());
      return;
    }
    absl::Status status = absl::OkStatus();
    if (!expected_sha256_.empty() && absl::AsciiStrToLower(expected_sha256_) != file->sha256)
      status = absl::InvalidArgumentError(
          absl::StrCat("sha256 mismatch: the header says ", expected_sha256_, ", the bytes hash to ", file->sha256));
    absl::StatusOr<v1::Artifact> artifact = status.ok() ? on_committed(*file) : absl::StatusOr<v1::Artifact>(status);
    if (!artifact.ok()) {
      std::error_code ec;
      std::filesystem::remove(ctx_.files.path_of(artifact_id_), ec);
      fail(artifact.status());
      return;
    }
    spdlog::info("event=artifact_stored artifact={} kind={} job={} bytes={} sha256={}", artifact->id(),
                 artifact->kind(), artifact->job_id(), artifact->bytes(), artifact->sha256());
    *response_->mutable_artifact() = std::move(*artifact);
    finish(grpc::Status::OK);
  }

  Response* response_;
  Request request_;
  std::unique_ptr<ArtifactWriter> writer_;
  StreamTimer::Id timer_id_ = 0;
  std::atomic<std::uint64_t> received_{0};  // read by the timer's log line
};

class DatasetUpload final : public UploadReactor<v1::UploadDatasetRequest, v1::UploadDatasetResponse> {
 public:
  using UploadReactor::UploadReactor;

 private:
  absl::Status on_header(const v1::UploadDatasetRequest& request) override {
    const v1::DatasetHeader& h = request.header();
    AR_RETURN_IF_ERROR(check_name(h.name(), "header.name"));
    if (h.total_bytes() == 0) return absl::InvalidArgumentError("header.total_bytes is 0");
    if (!h.sha256().empty() && !io::is_sha256_hex(h.sha256()))
      return absl::InvalidArgumentError("header.sha256 is not 64 hex digits");
    header_ = h;
    expected_sha256_ = h.sha256();
    return open_writer(h.total_bytes());
  }

  absl::StatusOr<v1::Artifact> on_committed(const WrittenFile& file) override {
    v1::Artifact artifact;
    artifact.set_id(artifact_id_);
    artifact.set_kind("dataset");
    artifact.set_name(header_.name());
    artifact.set_bytes(file.bytes);
    artifact.set_sha256(file.sha256);
    artifact.set_created_unix_ms(unix_ms(ctx_.clock.now()));
    AR_RETURN_IF_ERROR(ctx_.store.add_artifact(artifact));
    return artifact;
  }

  v1::DatasetHeader header_;
};

class JobArtifactUpload final : public UploadReactor<v1::UploadJobArtifactRequest, v1::UploadJobArtifactResponse> {
 public:
  using UploadReactor::UploadReactor;

 private:
  absl::Status on_header(const v1::UploadJobArtifactRequest& request) override {
    const v1::JobArtifactHeader& h = request.header();
    AR_RETURN_IF_ERROR(ctx_.store.lease(h.lease_id()).status());  // ABORTED for a stale lease
    if (h.kind() != "checkpoint" && h.kind() != "result" && h.kind() != "log")
      return absl::InvalidArgumentError(absl::StrCat("header.kind '", h.kind(), "' is not checkpoint, result or log"));
    AR_RETURN_IF_ERROR(check_name(h.name(), "header.name"));
    if (!io::is_sha256_hex(h.sha256())) return absl::InvalidArgumentError("header.sha256 is required (64 hex digits)");
    header_ = h;
    expected_sha256_ = h.sha256();
    return open_writer(h.total_bytes());
  }

  absl::StatusOr<v1::Artifact> on_committed(const WrittenFile& file) override {
    v1::Artifact artifact;
    artifact.set_id(artifact_id_);
    artifact.set_kind(header_.kind());
    artifact.set_name(header_.name());
    artifact.set_bytes(file.bytes);
    artifact.set_sha256(file.sha256);
    AR_ASSIGN_OR_RETURN(artifact, ctx_.store.add_job_artifact(header_, std::move(artifact)));
    if (artifact.kind() == "checkpoint") ctx_.metrics.checkpoint_written();
    return artifact;
  }

  v1::JobArtifactHeader header_;
};

class DownloadReactor final : public grpc::ServerWriteReactor<v1::ArtifactChunk> {
 public:
  explicit DownloadReactor(ServiceContext ctx) : ctx_(ctx) {}

  void start(const absl::Status& auth, const v1::DownloadArtifactRequest& request) {
    if (!auth.ok()) {
      Finish(to_grpc(auth));
      return;
    }
    absl::StatusOr<v1::Artifact> artifact = ctx_.store.artifact(request.artifact_id());
    if (!artifact.ok()) {
      Finish(to_grpc(artifact.status()));
      return;
    }
    if (request.offset() > artifact->bytes()) {
      Finish(grpc::Status(grpc::StatusCode::OUT_OF_RANGE,
                          absl::StrCat("offset ", request.offset(), " is past the artifact's ", artifact->bytes(), " bytes")));
      return;
    }
    in_.open(ctx_.files.path_of(artifact->id()), std::ios::binary);
    if (!in_) {
      Finish(grpc::Status(grpc::StatusCode::DATA_LOSS, absl::StrCat("artifact file ", artifact->id(), " is missing")));
      return;
    }
    in_.seekg(static_cast<std::streamoff>(request.offset()));
    offset_ = request.offset();
    total_ = artifact->bytes();
    spdlog::info("event=download_started artifact={} offset={} bytes={}", artifact->id(), offset_, total_);
    *chunk_.mutable_artifact() = std::move(*artifact);
    send_next();
  }

  void OnWriteDone(bool ok) override {
    if (!ok) {
      Finish(grpc::Status::CANCELLED);
      return;
    }
    if (offset_ >= total_) {
      Finish(grpc::Status::OK);
      return;
    }
    chunk_.clear_artifact();
    send_next();
  }

  void OnDone() override { delete this; }

 private:
  void send_next() {
    const std::uint64_t n = std::min<std::uint64_t>(static_cast<std::uint64_t>(ctx_.config.chunk_bytes), total_ - offset_);
    std::string* data = chunk_.mutable_data();
    data->resize(n);
    in_.read(data->data(), static_cast<std::streamsize>(n));
    if (static_cast<std::uint64_t>(in_.gcount()) != n) {
      Finish(grpc::Status(grpc::StatusCode::DATA_LOSS, "artifact file is shorter than recorded"));
      return;
    }
    chunk_.set_offset(offset_);
    offset_ += n;
    ctx_.metrics.downloaded(n);
    StartWrite(&chunk_);
  }

  ServiceContext ctx_;
  std::ifstream in_;
  std::uint64_t offset_ = 0, total_ = 0;
  v1::ArtifactChunk chunk_;
};

}  // namespace

grpc::ServerReadReactor<v1::UploadDatasetRequest>* start_dataset_upload(ServiceContext ctx,
                                                                        grpc::CallbackServerContext* context,
                                                                        v1::UploadDatasetResponse* response) {
  auto* reactor = new DatasetUpload(ctx, context, response);
  reactor->begin(ctx.tokens.check(*context));
  return reactor;
}

grpc::ServerReadReactor<v1::UploadJobArtifactRequest>* start_job_artifact_upload(
    ServiceContext ctx, grpc::CallbackServerContext* context, v1::UploadJobArtifactResponse* response) {
  auto* reactor = new JobArtifactUpload(ctx, context, response);
  reactor->begin(ctx.worker_tokens.check(*context));
  return reactor;
}

grpc::ServerWriteReactor<v1::ArtifactChunk>* start_download(ServiceContext ctx, const TokenSet& tokens,
                                                            grpc::CallbackServerContext* context,
                                                            const v1::DownloadArtifactRequest* request) {
  auto* reactor = new DownloadReactor(ctx);
  reactor->start(tokens.check(*context), *request);
  return reactor;
}

}  // namespace autorig::server
