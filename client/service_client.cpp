#include "client/service_client.h"

#include "client/flag_value.h"

#include <absl/status/status.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/support/byte_buffer.h>

#include <cstdlib>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <sstream>

namespace autorig::client {
namespace {

std::string env_or(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::string(v) : fallback;
}

// Largest message either way: a rigged GLB of a 2M-vertex mesh is ~100 MB.
constexpr int kMaxMessageBytes = 512 << 20;

}  // namespace

ConnectionOptions take_connection_options(std::vector<std::string>& args) {
  ConnectionOptions o;
  o.server = env_or("AUTORIG_SERVER", kDefaultServer);
  o.token = env_or("AUTORIG_TOKEN", "");
  std::vector<std::string> rest;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> const std::string& { return flag_value(args, i); };
    if (a == "--server") o.server = value();
    else if (a == "--token") o.token = value();
    else if (a == "--tls-ca") o.tls_ca = value();
    else if (a == "--json") o.json = true;
    else if (a == "--timeout") {
      const std::string v = value();
      char* end = nullptr;
      o.timeout_seconds = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end || !(o.timeout_seconds > 0))
        throw std::invalid_argument("--timeout wants seconds > 0, got \"" + v + "\"");
    } else rest.push_back(a);
  }
  args = std::move(rest);
  return o;
}

int exit_code_for(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return exit_code::kOk;
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::OUT_OF_RANGE:
    case grpc::StatusCode::ALREADY_EXISTS: return exit_code::kInvalidInput;
    case grpc::StatusCode::NOT_FOUND: return exit_code::kNotFound;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED: return exit_code::kUnavailable;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED: return exit_code::kUnauthenticated;
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return exit_code::kResourceExhausted;
    default: return exit_code::kFailure;
  }
}

bool is_message_size_refusal(const grpc::Status& status) {
  return status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED &&
         status.error_message().find("larger than max") != std::string::npos;
}

std::string status_code_name(grpc::StatusCode code) {
  // gRPC's and absl's codes are the same numbers with the same names.
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

std::string describe_status(const grpc::Status& status, const std::string& what,
                            const ConnectionOptions& options) {
  std::ostringstream m;
  m << what << ": " << status_code_name(status.error_code());
  if (!status.error_message().empty()) m << ": " << status.error_message();
  switch (status.error_code()) {
    case grpc::StatusCode::UNAVAILABLE:
      m << " (is rig-server running at " << options.server
        << "? start one with `rigctl serve`, or pass --server / set AUTORIG_SERVER)";
      break;
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      m << " (no answer within " << options.timeout_seconds << " s; raise --timeout)";
      break;
    case grpc::StatusCode::UNAUTHENTICATED:
      m << (options.token.empty() ? " (the server wants a bearer token: pass --token or set AUTORIG_TOKEN)"
                                  : " (the server rejected the token given by --token / AUTORIG_TOKEN)");
      break;
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      // Retrying the same bytes cannot help, but the streamed batch path takes files up to
      // max_upload_bytes.
      if (is_message_size_refusal(status))
        m << " (the request is over the server's max_message_bytes: rig the file as a batch job, `rigctl "
             "predict-job FILE`, which streams it, or raise rig-server --max-message-bytes)";
      else
        m << " (the server is at a limit: retry later, or send less)";
      break;
    case grpc::StatusCode::UNIMPLEMENTED:
      m << " (the server at " << options.server << " does not offer this call: an older rig-server?)";
      break;
    default: break;
  }
  return m.str();
}

std::string read_file_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw CommandError(exit_code::kFailure, path + ": cannot open");
  std::ostringstream s;
  s << f.rdbuf();
  if (f.bad()) throw CommandError(exit_code::kFailure, path + ": read error");
  return std::move(s).str();
}

std::shared_ptr<grpc::Channel> make_channel(const ConnectionOptions& options) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(kMaxMessageBytes);
  args.SetMaxSendMessageSize(kMaxMessageBytes);
  std::shared_ptr<grpc::ChannelCredentials> creds;
  if (options.tls_ca.empty()) {
    creds = grpc::InsecureChannelCredentials();
  } else {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = read_file_bytes(options.tls_ca);
    creds = grpc::SslCredentials(ssl);
  }
  return grpc::CreateCustomChannel(options.server, creds, args);
}

bool health_serving(const std::shared_ptr<grpc::Channel>& channel, double deadline_seconds,
                    std::string* detail) {
  // grpc.health.v1 without its generated code: HealthCheckRequest{service = ""} is the
  // empty message; HealthCheckResponse is field 1, a varint ServingStatus (1 = SERVING).
  grpc::GenericStub stub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() +
                   std::chrono::microseconds(static_cast<long long>(deadline_seconds * 1e6)));
  grpc::Slice empty_message("");  // a ByteBuffer must hold a slice, even an empty one
  grpc::ByteBuffer request(&empty_message, 1), response;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  stub.UnaryCall(&ctx, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                 [&](grpc::Status s) {
                   std::lock_guard lock(mu);
                   status = std::move(s);
                   done = true;
                   cv.notify_all();
                 });
  std::unique_lock lock(mu);
  cv.wait(lock, [&] { return done; });
  if (!status.ok()) {
    if (detail) *detail = std::string(status_code_name(status.error_code())) + ": " + status.error_message();
    return false;
  }
  std::vector<grpc::Slice> slices;
  std::string bytes;
  if (response.Dump(&slices).ok())
    for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  int serving_status = 0;  // UNKNOWN when the field is absent
  for (std::size_t i = 0; i + 1 < bytes.size();) {
    const auto key = static_cast<unsigned char>(bytes[i++]);
    if (key != 0x08) break;  // field 1, varint; nothing else is in the message
    serving_status = static_cast<unsigned char>(bytes[i++]) & 0x7f;
  }
  if (serving_status != 1 && detail)
    *detail = serving_status == 2 ? "NOT_SERVING" : "serving status " + std::to_string(serving_status);
  return serving_status == 1;
}

ServiceClient::ServiceClient(ConnectionOptions options)
    : options_(std::move(options)),
      channel_(make_channel(options_)),
      stub_(autorig::v1::RigService::NewStub(channel_)) {}

std::unique_ptr<grpc::ClientContext> ServiceClient::context(double deadline_seconds) const {
  auto ctx = std::make_unique<grpc::ClientContext>();
  const double d = deadline_seconds < 0 ? options_.timeout_seconds : deadline_seconds;
  if (d > 0)
    ctx->set_deadline(std::chrono::system_clock::now() +
                      std::chrono::microseconds(static_cast<long long>(d * 1e6)));
  if (!options_.token.empty()) ctx->AddMetadata("authorization", "Bearer " + options_.token);
  return ctx;
}

void ServiceClient::check(const grpc::Status& status, const std::string& what) const {
  if (!status.ok()) throw RpcError(status, describe_status(status, what, options_));
}

bool ServiceClient::health_serving(double deadline_seconds, std::string* detail) const {
  return autorig::client::health_serving(channel_, deadline_seconds, detail);
}

}  // namespace autorig::client
