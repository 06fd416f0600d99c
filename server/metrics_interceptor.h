// A gRPC server interceptor that counts every finished call by method and status code and
// observes its latency (ServerMetrics::rpc_finished), for all services including health
// and reflection.  A call that ends without sending a status (client cancelled) counts as
// CANCELLED.
#pragma once

#include "server/clock.h"
#include "server/metrics.h"

#include <grpcpp/support/server_interceptor.h>

#include <string>

namespace autorig::server {

std::string status_code_name(grpc::StatusCode code);

// The `method` label of a call: "autorig.v1.RigService/Predict" for the methods this server
// serves (and gRPC's health and reflection), "other" for any other name a client sends, so
// clients cannot create unbounded metric series.
std::string method_label(std::string method);

class MetricsInterceptorFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  explicit MetricsInterceptorFactory(ServerMetrics& metrics) : metrics_(metrics) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override;

 private:
  ServerMetrics& metrics_;
};

}  // namespace autorig::server
