// What `rigctl predict` makes of a PredictResponse: a JSON summary, the rigged GLB on disk,
// and the competition's npy layout.
#pragma once

#include "autorig/v1/rig_service.pb.h"
#include "core/mesh/asset.h"
#include "core/rig/standard_rig.h"

#include <nlohmann/json.hpp>

#include <string>
#include <string_view>

namespace autorig::client {

// request_id, vertices, batch_size, model, timings, joints [[x,y,z]×22], joint_names,
// parents, skin_top_k, warnings.
nlohmann::json response_summary(const autorig::v1::PredictResponse& response);

// The response's joints (3 × 22) and its sparse skin made dense (22 × V, each column the
// vertex's k influences): convert::rig_from_response (proto/convert/predict_layout.h), which
// throws CommandError here when the response does not hold 66 joint values, or its skin is
// not `vertex_count` vertices of k in-range influences.
rig::StandardRig rig_from_response(const autorig::v1::PredictResponse& response,
                                   std::int64_t vertex_count);

// Writes `bytes` to `path` through a temporary file and a rename (no half-written output).
void write_bytes(const std::string& path, std::string_view bytes);

// The competition layout in DIR: the mesh is imported here (the same importer as the
// server's, so the same vertices in the same order), and the joints and vertices are
// normalized with the vertices' transform (core/mesh/normalize.h), as the competition's
// transformed_vertices.npy and predict_skeleton.npy are.  The skin is dense (N, 22).
void write_competition_layout(const std::string& dir, const autorig::v1::PredictResponse& response,
                              std::string_view mesh_bytes, std::string_view format_hint);


}  // namespace autorig::client
