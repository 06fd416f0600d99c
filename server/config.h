// Every limit and timing of rig-server, with its default.  Set from a JSON file
// (`--config F`, keys as below) and/or flags (`--max-batch-size 16`: the key with dashes);
// flags win.  docs/server.md explains each one.
#pragma once

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace autorig::server {

struct ServerConfig {
  // Predict input.
  std::int64_t max_vertices = 1'000'000;
  std::int64_t max_faces = 2'000'000;
  std::int64_t max_bones = 1024;
  std::int64_t max_message_bytes = 64ll << 20;    // gRPC receive and send limit
  // gRPC transport: memory for all calls' buffers (a grpc::ResourceQuota; past it new calls
  // are refused RESOURCE_EXHAUSTED), concurrent calls per connection, keepalive pings.
  std::int64_t grpc_memory_bytes = 2ll << 30;
  std::int64_t max_streams_per_connection = 256;
  std::int64_t keepalive_time_ms = 60'000;        // ping an idle connection this often
  std::int64_t keepalive_timeout_ms = 20'000;     // and close it when the ping is not answered in this
  std::int64_t max_decoded_bytes = 512ll << 20;   // importer's budget for decompressed data
  // FBX / COLLADA / PLY / STL are read in rig-import (assimp_sandbox.h), killed past these.
  std::int64_t import_timeout_ms = 30'000;
  std::int64_t import_memory_bytes = 4ll << 30;
  std::int64_t sample_points = 1024;              // a mesh without faces needs this many vertices
  // Batching.
  std::int64_t queue_depth = 256;                 // predicts waiting for a batch; more → RESOURCE_EXHAUSTED
  std::int64_t max_batch_size = 8;
  std::int64_t batch_delay_ms = 10;               // the oldest request waits at most this for company
  std::int64_t predict_timeout_ms = 120'000;      // deadline of a Predict whose caller set none
  std::int64_t decode_threads = 2;
  // Predicts received and not yet decoded (waiting for or in a decode thread), and their
  // request bytes; more → RESOURCE_EXHAUSTED at once.  (queue_depth counts decoded ones.)
  std::int64_t decode_queue_depth = 64;
  std::int64_t decode_queue_bytes = 1ll << 30;
  // WatchJob streams: per job, and in all.
  std::int64_t max_watchers_per_job = 64;
  std::int64_t max_watchers = 1024;
  std::int64_t max_watchers_per_peer = 256;  // one client machine's streams (event_hub.h peer_host)
  std::int64_t max_watch_ms = 3'600'000;          // a stream this old ends UNAVAILABLE ("resume with after_sequence")
  // Jobs and workers.
  std::int64_t lease_timeout_ms = 15'000;
  std::int64_t heartbeat_interval_ms = 3'000;
  std::int64_t max_attempts = 3;
  std::int64_t max_job_runtime_ms = 0;            // a lease held longer is cancelled (0 = no limit)
  std::int64_t max_pull_wait_ms = 30'000;
  // Artifacts.
  std::int64_t max_upload_bytes = 4ll << 30;
  std::int64_t chunk_bytes = 1 << 20;             // DownloadArtifact / FetchArtifact chunk size
  std::int64_t upload_idle_timeout_ms = 60'000;   // an upload with no message this long → DEADLINE_EXCEEDED
  std::int64_t max_stored_bytes = 0;              // all artifacts plus uploads in progress (0 = no quota)
  // Retention (retention.h): ended jobs, with the artifacts no model uses, and loose
  // artifacts are deleted once older than retention_age_ms (0 = never), oldest first
  // while all artifacts hold more than retention_bytes (0 = no limit); checked every
  // retention_interval_ms.
  std::int64_t retention_age_ms = 30ll * 86'400'000;
  std::int64_t retention_bytes = 0;
  std::int64_t retention_interval_ms = 60'000;
  // Shutdown.
  std::int64_t drain_timeout_ms = 10'000;         // wait for queued predicts to finish
  std::int64_t shutdown_grace_ms = 5'000;         // then gRPC Shutdown with this deadline
};

// The configuration keys, in declaration order.
const std::vector<std::string>& config_keys();

// Sets one key from its decimal text; InvalidArgument for an unknown key, bad number or
// a value out of the key's range.
absl::Status set_config_value(ServerConfig& config, std::string_view key, std::string_view value);

// Overlays a JSON object of {key: integer}; unknown keys are InvalidArgument.
absl::Status apply_config_json(ServerConfig& config, std::string_view json_text);

// Cross-field checks (heartbeat interval below the lease timeout, chunk below message size).
absl::Status validate_config(const ServerConfig& config);

std::string config_to_json(const ServerConfig& config);

// The value of a key (config_keys()); 0 for an unknown key.
std::int64_t config_value(const ServerConfig& config, std::string_view key);

}  // namespace autorig::server
