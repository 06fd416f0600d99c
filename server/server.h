// rig-server assembled: the data directory (job store + artifacts), the model catalog,
// leases, the dispatcher, both gRPC services (callback API, health checking, reflection,
// message size limits, metrics interceptor, optional TLS) and the Prometheus exposer.
//
// shutdown(): health NOT_SERVING; new Predicts and SubmitJobs get UNAVAILABLE; queued
// predicts drain (drain_timeout_ms) while workers keep pulling; WatchJob streams end with
// UNAVAILABLE (clients resume by sequence); gRPC Shutdown with shutdown_grace_ms.  Every
// accepted job and event is already committed to SQLite, so nothing is lost.
#pragma once

#include "server/server_options.h"

#include <absl/status/statusor.h>

#include <memory>

namespace autorig::server {

class Clock;
class JobStore;
class WorkDispatcher;
class LeaseManager;
class ServerMetrics;

class RigServer {
 public:
  // `clock`: null = the system clock; otherwise it must outlive the server.
  static absl::StatusOr<std::unique_ptr<RigServer>> start(const ServerOptions& options, const Clock* clock = nullptr);
  ~RigServer();
  RigServer(const RigServer&) = delete;
  RigServer& operator=(const RigServer&) = delete;

  int port() const;          // the gRPC port actually bound
  int metrics_port() const;  // 0 when metrics are off
  void shutdown();           // graceful; idempotent

  JobStore& store();
  WorkDispatcher& dispatcher();
  LeaseManager& leases();
  ServerMetrics& metrics();

  struct Parts;

 private:
  explicit RigServer(std::unique_ptr<Parts> parts);
  std::unique_ptr<Parts> parts_;
};

}  // namespace autorig::server
