// What the gRPC services share; owned by RigServer (server.h), which outlives them.
#pragma once

#include "server/artifact_files.h"
#include "sandbox/assimp_sandbox.h"
#include "server/auth.h"
#include "server/clock.h"
#include "server/config.h"
#include "server/event_hub.h"
#include "server/ids.h"
#include "server/job_store.h"
#include "server/lease_manager.h"
#include "server/metrics.h"
#include "server/model_catalog.h"
#include "server/retention.h"
#include "server/stream_timer.h"
#include "server/task_pool.h"
#include "server/work_dispatcher.h"
#include "server/worker_registry.h"

#include <atomic>

namespace autorig::server {

struct ServiceContext {
  const ServerConfig& config;
  const Clock& clock;
  IdGenerator& ids;
  JobStore& store;
  ArtifactFiles& files;
  Retention& retention;
  ModelCatalog& catalog;
  LeaseManager& leases;
  WorkerRegistry& workers;
  WorkDispatcher& dispatcher;
  EventHub& hub;
  ServerMetrics& metrics;
  TaskPool& decode_pool;
  StreamTimer& stream_timer;
  const sandbox::SandboxLimits& import_sandbox;  // FBX / COLLADA / PLY / STL go through rig-import
  const TokenSet& tokens;         // RigService calls that change state
  const TokenSet& worker_tokens;  // every WorkerService call
  std::atomic<bool>& draining;
};

}  // namespace autorig::server
