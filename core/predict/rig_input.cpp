#include "core/predict/rig_input.h"

#include <absl/strings/str_cat.h>
#include <Eigen/Geometry>

#include <cmath>
#include <stdexcept>

namespace autorig::predict {

namespace {

template <class... Parts>
absl::Status bad(const Parts&... parts) {
  return absl::InvalidArgumentError(absl::StrCat(parts...));
}

}  // namespace

absl::StatusOr<mesh::Normalization> check_rig_vertices(const Eigen::Ref<const mesh::Matrix3Xf>& vertices,
                                                       const RigInputLimits& limits) {
  const std::int64_t V = vertices.cols();
  if (V == 0) return bad("the mesh has no vertices");
  if (V > limits.max_vertices) return bad(V, " vertices exceed the limit of ", limits.max_vertices, " (max_vertices)");
  for (Eigen::Index v = 0; v < V; ++v)
    if (!vertices.col(v).allFinite()) return bad("vertex ", v, " has a non-finite (NaN or infinite) coordinate");
  try {
    return mesh::fit_normalization(vertices);
  } catch (const std::invalid_argument&) {
    return bad("zero extent: all vertices at one point, or an extent beyond float range (the normalization "
               "divides by it)");
  }
}

absl::Status check_rig_faces(const Eigen::Ref<const mesh::Matrix3Xf>& vertices,
                             const Eigen::Ref<const mesh::Matrix3Xi>& faces, const mesh::Normalization& frame,
                             const RigInputLimits& limits) {
  const std::int64_t V = vertices.cols(), F = faces.cols();
  if (F > limits.max_faces) return bad(F, " faces exceed the limit of ", limits.max_faces, " (max_faces)");
  for (Eigen::Index f = 0; f < F; ++f)
    for (int k = 0; k < 3; ++k)
      if (faces(k, f) < 0 || faces(k, f) >= V)
        return bad("face ", f, " has vertex index ", faces(k, f), " out of range [0, ", V, ")");
  if (F == 0) {
    if (V < limits.sample_points)
      return bad("the mesh has no faces and only ", V, " vertices; sampling without faces needs at least ",
                 limits.sample_points);
    return absl::OkStatus();
  }
  if (limits.vertex_samples >= limits.sample_points) return absl::OkStatus();
  // The sampler draws faces by area in the normalized cube: some face must have one there.
  for (Eigen::Index f = 0; f < F; ++f) {
    const Eigen::Vector3d v0 = ((vertices.col(faces(0, f)) - frame.centre) / frame.scale).cast<double>();
    const Eigen::Vector3d e1 = ((vertices.col(faces(1, f)) - frame.centre) / frame.scale).cast<double>() - v0;
    const Eigen::Vector3d e2 = ((vertices.col(faces(2, f)) - frame.centre) / frame.scale).cast<double>() - v0;
    if (e1.cross(e2).squaredNorm() > 0) return absl::OkStatus();
  }
  return bad("every one of the ", F, " faces has zero area: no surface to sample");
}

absl::StatusOr<mesh::Normalization> check_rig_input(const Eigen::Ref<const mesh::Matrix3Xf>& vertices,
                                                    const Eigen::Ref<const mesh::Matrix3Xi>& faces,
                                                    const RigInputLimits& limits) {
  absl::StatusOr<mesh::Normalization> frame = check_rig_vertices(vertices, limits);
  if (!frame.ok()) return frame;
  if (absl::Status st = check_rig_faces(vertices, faces, *frame, limits); !st.ok()) return st;
  return frame;
}

}  // namespace autorig::predict
