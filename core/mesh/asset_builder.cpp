#include "core/mesh/asset_builder.h"

#include "core/mesh/asset_checks.h"

#include "core/mesh/str_cat.h"

#include <cmath>
#include <utility>

namespace autorig::mesh {

AssetBuilder::AssetBuilder(std::string source, std::string format, const ImportLimits& limits)
    : source_(std::move(source)), format_(std::move(format)), limits_(limits) {}

std::int64_t AssetBuilder::vertices_left() const { return std::max<std::int64_t>(0, limits_.max_vertices - vertex_count_); }
std::int64_t AssetBuilder::faces_left() const { return std::max<std::int64_t>(0, limits_.max_faces - face_count_); }

absl::StatusOr<std::int64_t> AssetBuilder::add_part(std::string name, Matrix3Xf positions, Matrix3Xi triangles,
                                                    GltfSource gltf) {
  const std::int64_t n = positions.cols(), f = triangles.cols();
  if (auto st = check_count(source_, "vertices", vertex_count_ + n, limits_.max_vertices); !st.ok()) return st;
  if (auto st = check_count(source_, "faces", face_count_ + f, limits_.max_faces); !st.ok()) return st;
  MeshPart part;
  part.name = std::move(name);
  part.vertex_offset = vertex_count_;
  part.vertex_count = n;
  part.face_offset = face_count_;
  part.face_count = f;
  part.gltf = gltf;
  parts_.push_back(std::move(part));
  positions_.push_back(std::move(positions));
  triangles_.push_back(std::move(triangles));
  vertex_count_ += n;
  face_count_ += f;
  return parts_.back().vertex_offset;
}

absl::StatusOr<RiggedAsset> AssetBuilder::finish(std::vector<Bone> bones, std::vector<HumanoidBone> humanoid) {
  RiggedAsset a;
  a.source = source_;
  a.format = format_;
  a.skins = skins_;
  a.warnings = std::move(warnings_);
  a.humanoid = std::move(humanoid);
  if (auto st = check_count(source_, "bones", static_cast<std::int64_t>(bones.size()), limits_.max_bones); !st.ok())
    return st;

  a.vertices.resize(3, vertex_count_);
  a.faces.resize(3, face_count_);
  for (std::size_t i = 0; i < parts_.size(); ++i) {
    const MeshPart& p = parts_[i];
    a.vertices.middleCols(p.vertex_offset, p.vertex_count) = positions_[i];
    a.faces.middleCols(p.face_offset, p.face_count) = triangles_[i].array() + static_cast<std::int32_t>(p.vertex_offset);
  }
  positions_.clear();
  triangles_.clear();
  a.parts = std::move(parts_);

  if (!bones.empty()) {
    // The skin is dense (bones × vertices): bound its size before allocating.
    const double bytes = 4.0 * static_cast<double>(bones.size()) * static_cast<double>(vertex_count_);
    if (bytes > static_cast<double>(limits_.max_decoded_bytes))
      return absl::InvalidArgumentError(str_cat(source_, ": skin of ", bones.size(), " bones x ", vertex_count_,
                                                     " vertices exceeds the memory limit of ", limits_.max_decoded_bytes,
                                                     " bytes"));
    a.skin = MatrixXf::Zero(static_cast<Eigen::Index>(bones.size()), vertex_count_);
    for (const Weight& w : weights_) {
      if (w.bone < 0 || w.bone >= static_cast<int>(bones.size()) || w.vertex < 0 || w.vertex >= vertex_count_)
        return absl::InternalError(str_cat(source_, ": weight refers to bone ", w.bone, " / vertex ", w.vertex));
      a.skin(w.bone, w.vertex) += w.w;
    }
  }
  weights_.clear();
  a.bones = std::move(bones);
  if (auto st = finalize_asset(a, limits_); !st.ok()) return st;
  return a;
}

}  // namespace autorig::mesh
