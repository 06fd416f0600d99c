// absl::Status inside, grpc::Status at the edge, with the same code and message.
#pragma once

#include <absl/status/status.h>
#include <grpcpp/support/status.h>

namespace autorig::server {

inline grpc::Status to_grpc(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

inline absl::Status to_absl(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
}

}  // namespace autorig::server
