// The assimp formats (FBX, COLLADA, PLY, STL) of untrusted requests and datasets are read in
// a child process, rig-import, not in rig-server or a rig-worker rank; the conversion of
// OBJ, FBX and COLLADA files to a GLB that keeps their materials (mesh::read_self_contained)
// runs there too.  assimp 5.2 hangs and leaks on some hostile files (docs/security.md;
// fuzz_assimp found a 336-byte PLY that never returns).  The child runs with an
// address-space and CPU limit, no file writes and no core dumps; it is killed at the
// wall-clock timeout.  Its answer is the asset stream of core/mesh/asset_codec.h (or the
// GLB), decoded here under the request's limits.
//
//   hang / timeout       DeadlineExceeded "… did not finish within … (import_timeout_ms)"
//                        (a Predict answers it INVALID_ARGUMENT: retrying the file cannot help)
//   memory limit, crash  InvalidArgument "… rig-import ended by signal …"
//   importer error       the child's status code and message
#pragma once

#include "core/mesh/asset.h"
#include "core/mesh/glb_pack.h"

#include <absl/status/statusor.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

namespace autorig::sandbox {

struct SandboxLimits {
  std::string helper;                   // path of rig-import
  std::chrono::milliseconds timeout{30'000};
  std::int64_t memory_bytes = 4ll << 30;  // the child's RLIMIT_AS
};

absl::StatusOr<mesh::RiggedAsset> import_in_sandbox(std::string_view bytes, const std::string& format,
                                                    const std::string& source, const mesh::ImportLimits& limits,
                                                    const SandboxLimits& sandbox);

// The file at `path` converted to a GLB that keeps its materials (mesh::assimp_to_glb) by
// rig-import, which reads it and its folder; errors as import_in_sandbox's.
absl::StatusOr<mesh::PackedGlb> convert_in_sandbox(const std::string& path, const mesh::ImportLimits& limits,
                                                   const SandboxLimits& sandbox);

// `limits` with ImportLimits::assimp_reader and assimp_converter going through rig-import.
mesh::ImportLimits sandboxed(mesh::ImportLimits limits, const SandboxLimits& sandbox);

// rig-import --to-glb's answer: the GLB's length, a newline, the GLB, one warning a line.
std::string encode_packed_glb(const mesh::PackedGlb& packed);
absl::StatusOr<mesh::PackedGlb> decode_packed_glb(std::string_view bytes);

// rig-import next to the running executable, else the one of this build tree; "" if neither exists.
std::string default_import_helper();

}  // namespace autorig::sandbox
