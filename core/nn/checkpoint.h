// Versioned, self-describing, checksummed checkpoints (byte layout: docs/checkpoint.md).
//
//   preamble (24 bytes): magic "ARIGCKPT", u32 version, u64 header length, u32 header CRC32
//   header: JSON (model config, tensor lists, optimizer, counters, RNG, metrics, blocks)
//   blocks: params, buffers[, optimizer m, v] — raw little-endian data, each with a CRC32
//
// Error contract (never a crash, never a read out of bounds, allocations bounded by the
// file size):
//   I/O failure                          NotFound / PermissionDenied / Internal (errno text)
//   not a checkpoint (bad magic)         InvalidArgument
//   unknown or future format version     Unimplemented
//   truncated, CRC mismatch, bad header  DataLoss
//   invalid data handed to save          InvalidArgument
//   architecture differs (restore_into)  FailedPrecondition, naming the first mismatch
#pragma once

#include "core/nn/optimizer.h"
#include "core/nn/param_store.h"
#include "core/nn/rng.h"
#include "core/nn/tensor.h"

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace autorig::nn {

inline constexpr char kCheckpointMagic[8] = {'A', 'R', 'I', 'G', 'C', 'K', 'P', 'T'};
inline constexpr std::uint32_t kCheckpointVersion = 1;

enum class StorageDtype { kFloat32, kFloat16 };

struct CheckpointTensor {
  std::string name;
  Index rows = 0;
  Index cols = 0;
  Index size() const { return rows * cols; }
};

struct CheckpointOptimizer {
  std::string name;  // "adam" / "adamw"; empty = no optimizer recorded
  nlohmann::json hyperparameters = nlohmann::json::object();
  std::int64_t step = 0;
  // First and second moments, one per parameter element (params order).  Empty when
  // not stored (float16 checkpoints omit them).
  std::vector<float> m, v;
};

struct CheckpointData {
  nlohmann::json model_config = nlohmann::json::object();  // ModelConfig JSON, caller-made
  std::vector<CheckpointTensor> params, buffers;           // in storage order
  std::vector<float> param_values;   // concatenation of params, each column-major
  std::vector<float> buffer_values;  // concatenation of buffers
  CheckpointOptimizer optimizer;
  std::int64_t epoch = 0;
  std::int64_t global_step = 0;
  Rng::State rng{};
  nlohmann::json metrics = nlohmann::json::object();
  // save: how params are written (float16 rounds to nearest even and drops optimizer
  // state; buffers stay float32).  load: how they were stored.
  StorageDtype param_storage = StorageDtype::kFloat32;
};

// Writes atomically: a temporary file in the same directory, fsync, rename, fsync of the
// directory.  On failure the previous file at `path` is untouched.
absl::Status save_checkpoint(const std::string& path, const CheckpointData& data);

absl::StatusOr<CheckpointData> load_checkpoint(const std::string& path);

// Copies the store's tensor list and values (params and buffers) into data.
void capture_model(const ParamStore<float>& store, CheckpointData& data);
// Copies name, hyperparameters, step and moments into data.optimizer.
void capture_optimizer(const AdamOptimizer<float>& opt, CheckpointData& data);

// Checks that the checkpoint's tensors are exactly the store's (same names, same shapes;
// matched by name, so registration order may differ), then copies params and buffers.
// FailedPrecondition naming the first mismatch, in the model's order; the store is left
// unchanged on error.
absl::Status restore_into(const CheckpointData& data, ParamStore<float>& store);

// A warm start: copies every model tensor (parameter or buffer) whose name and shape the
// checkpoint also holds; the others keep their values.  Reports what it copied and kept
// (model tensor names, the store's order).  FailedPrecondition on a malformed tensor list,
// with the store unchanged.
struct PartialRestore {
  std::vector<std::string> copied, kept;
};
absl::StatusOr<PartialRestore> restore_matching(const CheckpointData& data, ParamStore<float>& store);

// Restores moments and step into opt (whose size must be store.size()), mapped by name
// like restore_into.  FailedPrecondition when the checkpoint has no optimizer state, a
// different optimizer name, or a different architecture.
absl::Status restore_optimizer(const CheckpointData& data, const ParamStore<float>& store,
                               AdamOptimizer<float>& opt);

// IEEE binary16 conversion (round to nearest, ties to even; overflow → ±inf; NaN kept).
std::uint16_t float_to_half(float f);
float half_to_float(std::uint16_t h);

}  // namespace autorig::nn
