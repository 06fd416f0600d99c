// The outer layer of a glTF file: a GLB container (12-byte header, a JSON chunk, an optional
// BIN chunk) or plain JSON text.  Every length is checked against the bytes present.
#pragma once

#include "absl/status/statusor.h"

#include <string_view>

namespace autorig::mesh {

struct GltfContainer {
  bool binary = false;   // GLB (also .vrm, which is GLB)
  std::string_view json;  // the JSON text (views into the caller's bytes)
  std::string_view bin;   // the BIN chunk; empty when absent or not GLB
};

// `what` names the input in messages.
absl::StatusOr<GltfContainer> split_gltf_container(std::string_view bytes, std::string_view what);

}  // namespace autorig::mesh
