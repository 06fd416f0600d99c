// `rigctl export-model IN.ckpt OUT.ckpt [--float32]`: a checkpoint as a model to ship —
// parameters in float16 (the default; optimizer state dropped, buffers stay float32),
// model config, epoch, step and metrics kept.  Loads back with core/nn/checkpoint.h.
#pragma once

#include <string>
#include <vector>

namespace autorig::client {

int run_export_model(const std::vector<std::string>& args);

}  // namespace autorig::client
