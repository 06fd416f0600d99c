// The training loop, as the worker's train runner and the standalone `rig-train` call it.
//
// Contract used by worker/ (keep these signatures; fields may be added):
//   * every rank calls run_training with the same TrainConfig and its own Communicator;
//   * rank 0's observer receives the events (other ranks may get a null observer);
//   * stop_requested() is asked on rank 0 once per step and its answer broadcast, so all
//     ranks stop at the same step; the trainer then writes a checkpoint and returns
//     TrainOutcome::kStopped;
//   * checkpoints are files written by rank 0 under TrainEnvironment::output_dir.
#pragma once

#include "core/mesh/asset.h"
#include "core/nn/thread_pool.h"
#include "core/train/communicator.h"
#include "core/train/train_config.h"

#include <absl/status/statusor.h>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>

namespace autorig::train {

// Parsed, validated trainer configuration (docs/training.md; fields: train_config.h).
// Unknown keys and out-of-range values are InvalidArgument naming the key.
absl::StatusOr<TrainConfig> parse_train_config(const nlohmann::json& json);
nlohmann::json to_json(const TrainConfig& config);

// A config from a job (config_json) must not name files on the worker: skeleton_checkpoint
// and init_checkpoint would load any file the worker can read (another user's model, or
// worse).  InvalidArgument "<what>: <key> names a file on the worker; …" for a config that
// sets one to a non-empty path.  (data.paths may stay: the worker replaces it with the job's
// dataset.)
absl::Status check_no_local_paths(const nlohmann::json& config, std::string_view what);

struct StepReport {
  std::int64_t epoch = 0, epochs = 0;
  std::int64_t step = 0, steps = 0;       // global step, total steps
  std::map<std::string, double> values;   // loss terms, lr, samples_per_second, …
};

struct EpochReport {
  std::int64_t epoch = 0, epochs = 0;
  std::int64_t step = 0;
  std::map<std::string, double> train;       // mean losses over the epoch
  std::map<std::string, double> validation;  // j2j, skin_l1, vertex_loss, …
  double seconds = 0;
};

struct CheckpointReport {
  std::string path;  // file written by rank 0
  std::int64_t epoch = 0, step = 0;
  bool best = false;
  std::map<std::string, double> metrics;
};

class TrainObserver {
 public:
  virtual ~TrainObserver() = default;
  virtual void on_step(const StepReport&) {}
  virtual void on_epoch(const EpochReport&) {}
  virtual void on_checkpoint(const CheckpointReport&) {}
  // Tolerated problems (a character skipped for missing joints, …), one line each.
  virtual void on_warning(const std::string&) {}
  virtual bool stop_requested() { return false; }
};

struct TrainEnvironment {
  Communicator* comm = nullptr;          // required
  nn::ThreadPool* pool = nullptr;        // compute threads of this rank (may be null)
  TrainObserver* observer = nullptr;     // rank 0; may be null
  std::string output_dir;                // checkpoints, metrics logs (rank 0 writes)
  std::optional<std::string> resume_from;  // a checkpoint to continue from exactly
  // Wall-clock seconds since the Unix epoch (log timestamps, step and epoch timing);
  // null = the system clock.  Injected so tests are exact.
  std::function<double()> clock;
  // How the data files are read (a worker's sandbox for assimp's formats; default: in process).
  mesh::ImportLimits import;
};

enum class TrainOutcome { kCompleted, kStopped };

struct TrainResult {
  TrainOutcome outcome = TrainOutcome::kCompleted;
  std::string best_checkpoint;   // path
  std::string last_checkpoint;   // path
  std::map<std::string, double> best_metrics;
  std::int64_t epochs_done = 0, steps_done = 0;
};

absl::StatusOr<TrainResult> run_training(const TrainConfig& config, const TrainEnvironment& env);

}  // namespace autorig::train
