// What a mesh must be for the rigger to rig it, checked in one place: by rig-server at
// admission (server/mesh_validation.cpp) and by the Rigger itself (core/predict/rigger.h),
// so the server never admits a mesh the worker must then refuse.
//
//   vertices 3 × V (the caller's units), faces 3 × F
//
// InvalidArgument naming the problem: no vertices; more than max_vertices / max_faces; a NaN
// or infinite coordinate; all vertices at one point or an extent beyond float range (the
// normalization divides by it); a face index outside [0, V); no faces and fewer than
// `sample_points` vertices; surface samples needed (vertex_samples < sample_points) and
// every face of zero area.
#pragma once

#include "core/mesh/asset.h"
#include "core/mesh/normalize.h"

#include <Eigen/Core>

#include <absl/status/statusor.h>

#include <cstdint>
#include <limits>

namespace autorig::predict {

struct RigInputLimits {
  std::int64_t max_vertices = std::numeric_limits<std::int64_t>::max();
  std::int64_t max_faces = std::numeric_limits<std::int64_t>::max();
  std::int64_t sample_points = 1024;  // RiggerOptions::num_points
  std::int64_t vertex_samples = 512;  // RiggerOptions::vertex_samples
};

// Both checks below, vertices first; the mesh's normalization (the one the rigger uses).
absl::StatusOr<mesh::Normalization> check_rig_input(const Eigen::Ref<const mesh::Matrix3Xf>& vertices,
                                                    const Eigen::Ref<const mesh::Matrix3Xi>& faces,
                                                    const RigInputLimits& limits);
// The vertices alone: count, finiteness, extent; their normalization.
absl::StatusOr<mesh::Normalization> check_rig_vertices(const Eigen::Ref<const mesh::Matrix3Xf>& vertices,
                                                       const RigInputLimits& limits);
// The faces of vertices that passed check_rig_vertices (`frame` its answer): count,
// indices, a surface to sample.
absl::Status check_rig_faces(const Eigen::Ref<const mesh::Matrix3Xf>& vertices,
                             const Eigen::Ref<const mesh::Matrix3Xi>& faces, const mesh::Normalization& frame,
                             const RigInputLimits& limits);

}  // namespace autorig::predict
