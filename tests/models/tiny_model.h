// A registered model at reduced widths: fast, and enough to exercise every layer (the
// networks themselves are pinned by the parity tests).  Shared by the predict and worker tests.
#pragma once

#include "core/models/model_config.h"

#include <cstdint>
#include <string>

namespace autorig::testing {

inline models::ModelConfig tiny_model(const std::string& name, std::uint64_t seed = 11) {
  models::ModelConfig c;
  c.model = name;
  c.seed = seed;
  c.stem = 8;
  c.local1 = 16;
  c.local2 = 16;
  c.npoint1 = 64;
  c.npoint2 = 32;
  c.nsample = 8;
  c.heads = 2;
  c.head_hidden = 16;
  c.fuse = 32;
  c.skin_feat = 16;
  c.skin_hidden = 16;
  return c;
}

}  // namespace autorig::testing
