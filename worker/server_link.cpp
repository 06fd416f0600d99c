#include "worker/status_text.h"
#include "worker/server_link.h"

#include <absl/strings/str_cat.h>
#include <spdlog/spdlog.h>

#include <fstream>
#include <sstream>

namespace autorig::worker {

absl::Status from_grpc(const grpc::Status& status) {
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
}

bool is_transient(const absl::Status& status) {
  // gRPC's own size refusal ("Received message larger than max (N vs. M)") is
  // RESOURCE_EXHAUSTED too, and no retry can make the message smaller.
  if (status.code() == absl::StatusCode::kResourceExhausted)
    return status.message().find("larger than max") == absl::string_view::npos;
  return status.code() == absl::StatusCode::kUnavailable || status.code() == absl::StatusCode::kDeadlineExceeded;
}

absl::StatusOr<std::unique_ptr<ServerLink>> ServerLink::connect(const LinkOptions& options) {
  if (options.address.empty()) return absl::InvalidArgumentError("--server is required");
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (!options.tls_ca_file.empty()) {
    std::ifstream in(options.tls_ca_file);
    if (!in) return absl::NotFoundError(absl::StrCat("cannot read --tls-ca ", options.tls_ca_file));
    std::ostringstream pem;
    pem << in.rdbuf();
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = pem.str();
    credentials = grpc::SslCredentials(ssl);
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options.max_message_bytes);
  args.SetMaxSendMessageSize(options.max_message_bytes);
  // Reconnect quickly after a server restart (gRPC's default backoff grows to 120 s).
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 5'000);
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 200);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 200);
  auto channel = grpc::CreateCustomChannel(options.address, credentials, args);
  return std::unique_ptr<ServerLink>(new ServerLink(options, std::move(channel)));
}

ServerLink::ServerLink(LinkOptions options, std::shared_ptr<grpc::Channel> channel)
    : options_(std::move(options)), channel_(std::move(channel)), stub_(v1::WorkerService::NewStub(channel_)) {}

void ServerLink::prepare(grpc::ClientContext& context, std::chrono::milliseconds timeout) const {
  if (!options_.token.empty()) context.AddMetadata("authorization", "Bearer " + options_.token);
  context.set_deadline(std::chrono::system_clock::now() + timeout);
}

absl::Status ServerLink::with_retry(const std::string& what, const StopFlag& stop,
                                    std::chrono::milliseconds give_up_after,
                                    const std::function<grpc::Status(grpc::ClientContext&)>& call) const {
  const auto start = std::chrono::steady_clock::now();
  Backoff backoff(std::chrono::milliseconds(100), std::chrono::milliseconds(5'000));
  for (int attempt = 1;; ++attempt) {
    grpc::ClientContext context;
    prepare(context);
    absl::Status status = from_grpc(call(context));
    if (status.ok() || !is_transient(status)) return status;
    const auto wait = backoff.next();
    if (std::chrono::steady_clock::now() - start + wait > give_up_after) return status;
    spdlog::warn("event=call_retry call={} attempt={} code={} retry_in_ms={} error=\"{}\"", what, attempt,
                 static_cast<int>(status.code()), wait.count(), status_text(status));
    if (stop.wait_for(wait)) return absl::CancelledError(absl::StrCat(what, ": stopping"));
  }
}

}  // namespace autorig::worker
