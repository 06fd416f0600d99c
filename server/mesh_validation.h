// Admission of a PredictRequest: the mesh is decoded (a file through core/mesh/import.h with
// the server's ImportLimits) or taken from raw arrays, and checked — counts within limits,
// finite coordinates, face indices in range, a non-degenerate extent, joints and options
// well formed — before anything is queued.  Every problem is InvalidArgument naming the
// field; a mesh over a size limit names the limit's config key.  With `sandbox`, the assimp
// formats are read in rig-import (assimp_sandbox.h); without, in this process (tests).
#pragma once

#include "autorig/v1/rig_service.pb.h"
#include "autorig/v1/worker_service.pb.h"
#include "sandbox/assimp_sandbox.h"
#include "server/config.h"

#include <absl/status/statusor.h>

#include <string>
#include <vector>

namespace autorig::server {

struct DecodedPredict {
  autorig::v1::PredictItem item;      // request_id, mesh arrays, joints, options
  std::vector<std::string> warnings;  // tolerated problems reported by the importer
};

absl::StatusOr<DecodedPredict> decode_predict_request(const autorig::v1::PredictRequest& request,
                                                      const ServerConfig& config,
                                                      const sandbox::SandboxLimits* sandbox = nullptr);

// The checks on raw arrays alone (also applied to decoded files).
absl::Status validate_mesh_arrays(const autorig::v1::MeshArrays& mesh, const ServerConfig& config,
                                  const std::string& field);

}  // namespace autorig::server
