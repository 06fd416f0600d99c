// From the wire to the Rigger and back, for one predict item (no MPI, no gRPC calls).
//
//   item.mesh.vertices 3·V floats (xyz interleaved) → 3 × V;  faces 3·F ints → 3 × F
//   item.joints        66 floats, or none            → 3 × 22
//   response.joints    66 floats in the mesh's units; parents 22; joint_names 22
//   response.skin      top-k per vertex (core/mesh/skin_influences.h), V·k entries
#pragma once

#include "autorig/v1/worker_service.pb.h"
#include "core/mesh/asset.h"
#include "core/predict/rigger.h"

#include <absl/status/statusor.h>

#include <optional>

namespace autorig::worker {

struct ItemMesh {
  mesh::Matrix3Xf vertices;  // 3 × V
  mesh::Matrix3Xi faces;     // 3 × F
  std::optional<predict::JointMatrix> joints;
};

// InvalidArgument naming the field for sizes that are not multiples of 3, no vertices,
// face indices out of range, non-finite values, or joints that are not 66 floats.
absl::StatusOr<ItemMesh> item_mesh(const v1::PredictItem& item);

// Option defaults and ranges (PredictOptions): skin_top_k 0 → 4, at most 22;
// glb_influences 0 → 4, at most 8.
absl::Status check_options(const v1::PredictOptions& options);

struct ResponseContext {
  v1::ModelVersion model;          // what the batch was computed with
  std::uint32_t batch_size = 0;    // items of the whole batch
  std::size_t share_size = 1;      // items this rank rigged in one forward
};

// The response for a rigged item: joints, parents, names by options.naming, sparse skin,
// the GLB when asked, the model version and this item's compute time (its own preparation
// and transfer, its part of the shared forward, and the export).
absl::StatusOr<v1::PredictResponse> build_response(const v1::PredictItem& item, const ItemMesh& mesh,
                                                   const predict::RigResult& result,
                                                   const ResponseContext& context);

// A failed item: the status's code (absl and gRPC codes agree) and message.
v1::PredictItemResult error_result(const std::string& request_id, const absl::Status& status);

}  // namespace autorig::worker
