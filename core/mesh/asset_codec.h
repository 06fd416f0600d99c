// A RiggedAsset as bytes, for handing an import from one process to another on the same
// machine (rig-import, the assimp sandbox: sandbox/assimp_sandbox.h).  Native byte order;
// the skin goes as its non-zero entries.  decode_asset checks every count against the bytes
// present and `limits`, and every index (faces, parents, skin, humanoid bones) against what
// it indexes, so a damaged or hostile stream is an InvalidArgument, never a bad asset.
//
//   "ARASSET1" source format skins | V, 3V f32 | F, 3F i32 | parts | bones (name, parent,
//   4×4 f32 bind) | nnz, (bone u32, vertex u32, weight f32)… | warnings | humanoid
#pragma once

#include "core/mesh/asset.h"

#include <absl/status/statusor.h>

#include <string>
#include <string_view>

namespace autorig::mesh {

std::string encode_asset(const RiggedAsset& asset);
absl::StatusOr<RiggedAsset> decode_asset(std::string_view bytes, const ImportLimits& limits);

}  // namespace autorig::mesh
