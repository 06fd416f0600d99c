#include "proto/convert/predict_layout.h"

#include "core/io/npy.h"
#include "core/mesh/competition_export.h"
#include "core/mesh/normalize.h"
#include "core/rig/skeleton.h"

#include <absl/strings/str_cat.h>

#include <cstring>
#include <stdexcept>

namespace autorig::convert {
namespace {

// A float32 C-order array of `shape` from `count` floats.
absl::StatusOr<std::string> float_npy(const float* data, std::size_t count, std::vector<std::int64_t> shape) {
  io::NpyArray a;
  a.shape = std::move(shape);
  a.dtype = io::NpyDtype::kFloat32;
  a.data.resize(count * sizeof(float));
  if (count > 0) std::memcpy(a.data.data(), data, a.data.size());
  return io::encode_npy(a);
}

}  // namespace

absl::StatusOr<rig::StandardRig> rig_from_response(const v1::PredictResponse& r, std::int64_t vertex_count) {
  if (r.joints_size() != 3 * rig::kNumJoints)
    return absl::InvalidArgumentError(
        absl::StrCat("the response holds ", r.joints_size(), " joint values, expected 66"));
  rig::StandardRig out;
  for (int j = 0; j < rig::kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) out.joints(c, j) = r.joints(3 * j + c);
  const auto& s = r.skin();
  const std::int64_t k = s.k();
  if (static_cast<std::int64_t>(s.vertex_count()) != vertex_count)
    return absl::InvalidArgumentError(
        absl::StrCat("the response's skin has ", s.vertex_count(), " vertices, the mesh ", vertex_count));
  if (k < 1 || s.joints_size() != vertex_count * k || s.weights_size() != vertex_count * k)
    return absl::InvalidArgumentError("the response's skin is not vertex_count x k influences");
  out.skin = mesh::MatrixXf::Zero(rig::kNumJoints, vertex_count);  // 22 × V
  for (std::int64_t v = 0; v < vertex_count; ++v)
    for (std::int64_t i = 0; i < k; ++i) {
      const auto e = static_cast<int>(v * k + i);
      const std::uint32_t joint = s.joints(e);
      if (joint >= static_cast<std::uint32_t>(rig::kNumJoints))
        return absl::InvalidArgumentError(absl::StrCat("the response's skin names joint ", joint));
      out.skin(joint, v) += s.weights(e);
    }
  return out;
}

absl::StatusOr<CompetitionLayout> competition_layout(const v1::PredictResponse& response,
                                                     const mesh::Matrix3Xf& vertices) {
  absl::StatusOr<rig::StandardRig> rig = rig_from_response(response, vertices.cols());
  if (!rig.ok()) return rig.status();
  mesh::Normalization n;
  try {
    n = mesh::fit_normalization(vertices);
  } catch (const std::invalid_argument& e) {
    return absl::InvalidArgumentError(absl::StrCat("cannot normalize the mesh: ", e.what()));
  }
  CompetitionLayout layout;
  layout.rig = std::move(*rig);
  const mesh::Matrix3Xf joints = n.apply(layout.rig.joints);  // 3 × 22
  layout.rig.joints = joints;
  layout.vertices = n.apply(vertices);  // 3 × V
  return layout;
}

absl::StatusOr<std::vector<std::pair<std::string, std::string>>> encode_competition_layout(
    const CompetitionLayout& layout) {
  const rig::StandardRig& rig = layout.rig;
  const std::int64_t N = layout.vertices.cols();
  if (rig.skin.rows() != rig::kNumJoints || rig.skin.cols() != N)
    return absl::InvalidArgumentError(absl::StrCat("the skin is ", rig.skin.rows(), " x ", rig.skin.cols(),
                                                   ", expected 22 x ", N));
  if (!rig.joints.allFinite() || !rig.skin.allFinite() || !layout.vertices.allFinite())
    return absl::InvalidArgumentError("a value of the layout is NaN or infinite");
  // Column-major 3 × 22, 22 × N and 3 × N are row-major (22, 3), (N, 22), (N, 3).
  std::vector<std::pair<std::string, std::string>> files;
  for (auto [name, data, count, shape] :
       {std::tuple{mesh::kPredictSkeletonFile, rig.joints.data(), static_cast<std::size_t>(rig.joints.size()),
                   std::vector<std::int64_t>{rig::kNumJoints, 3}},
        std::tuple{mesh::kPredictSkinFile, rig.skin.data(), static_cast<std::size_t>(rig.skin.size()),
                   std::vector<std::int64_t>{N, rig::kNumJoints}},
        std::tuple{mesh::kTransformedVerticesFile, layout.vertices.data(),
                   static_cast<std::size_t>(layout.vertices.size()), std::vector<std::int64_t>{N, 3}}}) {
    absl::StatusOr<std::string> bytes = float_npy(data, count, std::move(shape));
    if (!bytes.ok()) return bytes.status();
    files.emplace_back(name, std::move(*bytes));
  }
  return files;
}

}  // namespace autorig::convert
