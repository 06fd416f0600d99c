// The client side of rig-server shared by rigctl's service commands: connection flags, the
// channel, per-call contexts (deadline, bearer token) and how a grpc::Status becomes a message
// and an exit status.
//
// Connection flags, accepted by every service command (anywhere on its command line):
//   --server ADDR     host:port of rig-server (default $AUTORIG_SERVER, else 127.0.0.1:50051)
//   --token TOKEN     bearer token sent as `authorization: Bearer TOKEN` (default $AUTORIG_TOKEN)
//   --tls-ca FILE     connect with TLS, trusting the CA certificates in FILE (PEM)
//   --timeout SEC     deadline of each unary call (default 60; streams are not limited)
//   --json            machine output on stdout (logs stay on stderr)
//
// Exit statuses (docs/cli.md), one meaning each across every command:
//   0 ok   1 other failure   2 bad command line   3 invalid input (INVALID_ARGUMENT,
//   FAILED_PRECONDITION, OUT_OF_RANGE, ALREADY_EXISTS)   4 NOT_FOUND   5 server unreachable
//   or too slow (UNAVAILABLE, DEADLINE_EXCEEDED)   6 UNAUTHENTICATED / PERMISSION_DENIED
//   7 RESOURCE_EXHAUSTED   8 the job ended FAILED or CANCELLED
#pragma once

#include "autorig/v1/rig_service.grpc.pb.h"

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace autorig::client {

namespace exit_code {
inline constexpr int kOk = 0;
inline constexpr int kFailure = 1;
inline constexpr int kUsage = 2;
inline constexpr int kInvalidInput = 3;
inline constexpr int kNotFound = 4;
inline constexpr int kUnavailable = 5;
inline constexpr int kUnauthenticated = 6;
inline constexpr int kResourceExhausted = 7;
inline constexpr int kJobNotSucceeded = 8;
}  // namespace exit_code

inline constexpr const char* kDefaultServer = "127.0.0.1:50051";

struct ConnectionOptions {
  std::string server;  // host:port
  std::string token;   // empty: no authorization metadata
  std::string tls_ca;  // PEM file; empty: plaintext
  double timeout_seconds = 60;
  bool json = false;
};

// Removes the connection flags from `args` (wherever they are) and returns them, with the
// environment defaults filled in.  Throws std::invalid_argument on a flag without a value.
ConnectionOptions take_connection_options(std::vector<std::string>& args);

// A failed RPC, carried to the command's top level: `what()` is the helpful message.
class RpcError : public std::runtime_error {
 public:
  RpcError(grpc::Status status, const std::string& message)
      : std::runtime_error(message), status_(std::move(status)) {}
  const grpc::Status& status() const { return status_; }

 private:
  grpc::Status status_;
};

// A command failure with a chosen exit status (a job that failed, a checksum mismatch, …).
class CommandError : public std::runtime_error {
 public:
  CommandError(int code, const std::string& message) : std::runtime_error(message), code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

// The exit status of a gRPC status code (table above).
int exit_code_for(grpc::StatusCode code);

// gRPC's own refusal of a message over its size limit ("Received message larger than max"):
// resending the same bytes cannot succeed.
bool is_message_size_refusal(const grpc::Status& status);
// "INVALID_ARGUMENT", "UNAVAILABLE", …
std::string status_code_name(grpc::StatusCode code);
// The server's message plus what to do about it: `what` names the call ("Predict a.glb").
std::string describe_status(const grpc::Status& status, const std::string& what,
                            const ConnectionOptions& options);

class ServiceClient {
 public:
  explicit ServiceClient(ConnectionOptions options);

  const ConnectionOptions& options() const { return options_; }
  autorig::v1::RigService::Stub& stub() { return *stub_; }
  const std::shared_ptr<grpc::Channel>& channel() const { return channel_; }

  // A context with the bearer token and, when deadline_seconds > 0, a deadline
  // (default: options().timeout_seconds).
  std::unique_ptr<grpc::ClientContext> context(double deadline_seconds = -1) const;

  // Throws RpcError with describe_status() when `status` is not OK.
  void check(const grpc::Status& status, const std::string& what) const;

  // grpc.health.v1.Health/Check of the whole server: true when SERVING.  `detail` gets the
  // reason otherwise (status message, or the serving status).
  bool health_serving(double deadline_seconds, std::string* detail = nullptr) const;

 private:
  ConnectionOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<autorig::v1::RigService::Stub> stub_;
};

// Channel to `options.server`: TLS when tls_ca is set, large message limits (a rigged GLB
// can be tens of MB; the server enforces its own limits).
std::shared_ptr<grpc::Channel> make_channel(const ConnectionOptions& options);

// Health check over any channel (used by ServiceClient, `rigctl serve` and the tests).
bool health_serving(const std::shared_ptr<grpc::Channel>& channel, double deadline_seconds,
                    std::string* detail = nullptr);

// The whole contents of a file; throws CommandError(kFailure) naming it when unreadable.
std::string read_file_bytes(const std::string& path);

}  // namespace autorig::client
