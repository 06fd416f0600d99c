#include "server/metrics_interceptor.h"

#include <absl/status/status.h>
#include <google/protobuf/descriptor.h>

#include <set>
#include <chrono>

namespace autorig::server {
namespace {

class MetricsInterceptor final : public grpc::experimental::Interceptor {
 public:
  MetricsInterceptor(ServerMetrics& metrics, std::string method)
      : metrics_(metrics), method_(std::move(method)), start_(std::chrono::steady_clock::now()) {}

  ~MetricsInterceptor() override {
    if (!recorded_) record(grpc::StatusCode::CANCELLED);
  }

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS))
      record(methods->GetSendStatus().error_code());
    methods->Proceed();
  }

 private:
  void record(grpc::StatusCode code) {
    recorded_ = true;
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    metrics_.rpc_finished(method_, status_code_name(code), seconds);
  }

  ServerMetrics& metrics_;
  std::string method_;
  std::chrono::steady_clock::time_point start_;
  bool recorded_ = false;
};

}  // namespace

std::string status_code_name(grpc::StatusCode code) {
  // gRPC's and absl's codes are the same numbers with the same names.
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

std::string method_label(std::string method) {
  if (!method.empty() && method.front() == '/') method.erase(0, 1);
  static const std::set<std::string> kOthers = {"grpc.health.v1.Health/Check", "grpc.health.v1.Health/Watch",
                                                "grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo"};
  if (kOthers.count(method) > 0) return method;
  // Ours: any method of a service compiled in (autorig.v1.RigService, WorkerService).
  const auto slash = method.find('/');
  if (slash != std::string::npos && method.rfind("autorig.", 0) == 0) {
    const auto* service = google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(method.substr(0, slash));
    if (service != nullptr && service->FindMethodByName(method.substr(slash + 1)) != nullptr) return method;
  }
  return "other";
}

grpc::experimental::Interceptor* MetricsInterceptorFactory::CreateServerInterceptor(
    grpc::experimental::ServerRpcInfo* info) {
  return new MetricsInterceptor(metrics_, method_label(info->method() != nullptr ? info->method() : ""));
}

}  // namespace autorig::server
