// Rank 0's channel to rig-server's WorkerService: the stub, the bearer token, TLS, message
// size limits, and the retry rule every call of the worker follows.
//
// Retry rule: UNAVAILABLE (server down or restarting), DEADLINE_EXCEEDED of a short call
// and RESOURCE_EXHAUSTED are retried with exponential backoff until the call succeeds, the
// stop flag is set or `give_up_after` has passed; every other code is final.
#pragma once

#include "autorig/v1/worker_service.grpc.pb.h"
#include "worker/stop_flag.h"

#include <absl/status/statusor.h>
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>

namespace autorig::worker {

struct LinkOptions {
  std::string address;       // host:port
  std::string token;         // bearer token; empty = none
  std::string tls_ca_file;   // PEM roots; empty = plaintext
  int max_message_bytes = 256 << 20;
  std::chrono::milliseconds call_timeout{30'000};  // unary calls other than PullWork
};

absl::Status from_grpc(const grpc::Status& status);
bool is_transient(const absl::Status& status);

class ServerLink {
 public:
  static absl::StatusOr<std::unique_ptr<ServerLink>> connect(const LinkOptions& options);

  v1::WorkerService::Stub& stub() { return *stub_; }
  const LinkOptions& options() const { return options_; }

  // Adds the token and a deadline of now + timeout.
  void prepare(grpc::ClientContext& context, std::chrono::milliseconds timeout) const;
  void prepare(grpc::ClientContext& context) const { prepare(context, options_.call_timeout); }

  // Runs `call` (one attempt, fresh context each time) under the retry rule.  `what` names
  // the call in the log line of each retry.
  absl::Status with_retry(const std::string& what, const StopFlag& stop, std::chrono::milliseconds give_up_after,
                          const std::function<grpc::Status(grpc::ClientContext&)>& call) const;

 private:
  ServerLink(LinkOptions options, std::shared_ptr<grpc::Channel> channel);
  LinkOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::WorkerService::Stub> stub_;
};

}  // namespace autorig::worker
