// A PredictResponse turned back into arrays (no network, no files): the rig it describes,
// and the competition's npy layout of it (core/mesh/competition_export.h), for rigctl and
// for the worker's batch-prediction results.
//
//   response.joints 66 floats        → rig.joints 3 × 22 (the mesh's units)
//   response.skin   V·k influences   → rig.skin   22 × V (dense; each column the vertex's k)
//   layout: joints and vertices normalized with the vertices' transform (core/mesh/
//   normalize.h), as the competition's predict_skeleton.npy / transformed_vertices.npy are.
#pragma once

#include "autorig/v1/rig_service.pb.h"
#include "core/mesh/asset.h"
#include "core/rig/standard_rig.h"

#include <absl/status/statusor.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace autorig::convert {

// InvalidArgument when the response does not hold 66 joint values, or its skin is not
// `vertex_count` vertices of k ≥ 1 in-range influences.
absl::StatusOr<rig::StandardRig> rig_from_response(const autorig::v1::PredictResponse& response,
                                                   std::int64_t vertex_count);

struct CompetitionLayout {
  rig::StandardRig rig;  // joints 3 × 22 normalized, skin 22 × V
  mesh::Matrix3Xf vertices;  // 3 × V normalized
};

// The layout of a response for the mesh whose vertices (3 × V, the mesh's units, the
// importer's order) it was computed for.  InvalidArgument for a response that does not fit
// the mesh, or vertices that cannot be normalized (none, non-finite, zero extent).
absl::StatusOr<CompetitionLayout> competition_layout(const autorig::v1::PredictResponse& response,
                                                     const mesh::Matrix3Xf& vertices);

// The three files of the layout as .npy images: (name, bytes) for predict_skeleton.npy
// (22, 3), predict_skin.npy (N, 22) and transformed_vertices.npy (N, 3), float32, C order.
absl::StatusOr<std::vector<std::pair<std::string, std::string>>> encode_competition_layout(
    const CompetitionLayout& layout);

}  // namespace autorig::convert
