// rig-worker's command line (docs/worker.md).
#pragma once

#include "core/predict/rigger.h"

#include <absl/status/statusor.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace autorig::worker {

struct WorkerOptions {
  std::string server;            // --server host:port (required)
  std::string token_file;        // --token-file: the bearer token, one line
  std::string tls_ca;            // --tls-ca: PEM roots for a TLS server
  int threads_per_rank = 0;      // --threads-per-rank; 0 = max(1, cores / local ranks)
  std::string models_dir;        // --models-dir: <name>.ckpt of the builtin models
  std::string cache_dir;         // --cache-dir: fetched artifacts, datasets, job dirs
  std::string default_data;      // --default-data: the data of jobs without a dataset
  int model_cache = 2;           // --model-cache: model pairs kept loaded per rank
  bool mirror_average = predict::RiggerOptions{}.mirror_average;  // --mirror-average on|off
  int clouds = predict::RiggerOptions{}.clouds;  // --clouds K, 1..predict::kMaxClouds
  std::int64_t pull_wait_ms = 20'000;      // --pull-wait-ms (the server caps it at 30 s)
  std::int64_t heartbeat_ms = 0;           // --heartbeat-ms; 0 = the server's interval
  std::int64_t stall_timeout_ms = 600'000; // --stall-timeout-ms: a job silent this long gives its lease up; 0 = never
  int max_message_bytes = 256 << 20;       // --max-message-bytes
  std::uint64_t max_dataset_bytes = 8ull << 30;  // --max-dataset-bytes (unpacked)
  // Dataset files in assimp's formats (FBX, COLLADA, PLY, STL) are read in rig-import
  // (sandbox/assimp_sandbox.h), as rig-server reads requests: a hostile file in a dataset
  // cannot hang or abort a rank.
  std::string import_helper;                // --import-helper; empty = next to rig-worker or this build's
  std::int64_t import_timeout_ms = 30'000;  // --import-timeout-ms, per file
  std::int64_t import_memory_bytes = 4ll << 30;  // --import-memory-bytes, the child's address space
  std::string log_level = "info";          // --log-level trace|debug|info|warn|error
  bool help = false;
};

// Defaults that depend on the checkout: models_dir = <source>/models, default_data =
// <source>/../shared/data/valid when it exists, cache_dir = $TMPDIR/autorig-worker.
absl::StatusOr<WorkerOptions> parse_worker_options(const std::vector<std::string>& args,
                                                   const std::string& source_dir);
std::string worker_usage();

// max(1, cores / local_ranks) unless `requested` > 0.
int threads_per_rank(int requested, unsigned cores, int local_ranks);

}  // namespace autorig::worker
