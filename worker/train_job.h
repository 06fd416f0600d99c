// The pieces of a training job that need neither MPI nor gRPC: the trainer configuration
// of a TrainJobSpec, and a dataset artifact unpacked into a directory.
#pragma once

#include "autorig/v1/rig_service.pb.h"

#include <absl/status/statusor.h>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <string_view>

namespace autorig::worker {

// The trainer's JSON (core/train/train_config.h) for a job: the typed fields of the spec
// (model → model.model and, unless config_json says otherwise, the mode that fits it;
// epochs, batch_size, learning_rate → optim.lr, seed, checkpoint_every_steps when non-zero),
// then config_json merged over them (RFC 7386), then data.paths = [data_dir] (a job reads
// only its own dataset).  Validated with parse_train_config: InvalidArgument naming the key.
absl::StatusOr<nlohmann::json> train_config_json(const v1::TrainJobSpec& spec, const std::string& data_dir);

struct UnpackLimits {
  std::uint64_t max_total_bytes = 8ull << 30;  // all members together
  std::uint64_t max_members = 100'000;
};

// A dataset artifact into `dir` (created): a zip archive (by name ".zip", or zip magic
// unless the name is ".npz") has its file members written flat (directories dropped,
// name clashes numbered) — the trainer reads a directory without recursion; any other file
// is written as itself under `name`.  Member names are reduced to their last component, so
// "../x" cannot leave `dir`.  Returns the number of files written.
absl::StatusOr<int> unpack_dataset(std::string_view bytes, const std::string& name, const std::string& dir,
                                   const UnpackLimits& limits = {});

}  // namespace autorig::worker
