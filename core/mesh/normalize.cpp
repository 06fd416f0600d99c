#include "core/mesh/normalize.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace autorig::mesh {

Normalization fit_normalization(const Eigen::Ref<const Matrix3Xf>& vertices) {
  if (vertices.cols() == 0) throw std::invalid_argument("normalization: no vertices");
  if (!vertices.allFinite())
    throw std::invalid_argument("normalization: a vertex coordinate is NaN or infinite");
  const Eigen::Vector3f lo = vertices.rowwise().minCoeff();
  const Eigen::Vector3f hi = vertices.rowwise().maxCoeff();
  Normalization n;
  n.centre = (lo + hi) / 2.0f;
  n.scale = (hi - lo).maxCoeff() / 2.0f;
  // Overflow of hi − lo (coordinates near FLT_MAX) is as unusable as a zero extent.
  if (!(n.scale > 0.0f) || !std::isfinite(n.scale))
    throw std::invalid_argument("normalization: degenerate extent " + std::to_string(n.scale) +
                                " (all vertices at one point, or out of float range)");
  // So is overflow of lo + hi: x from 1e38 to 3e38 has a finite extent but an infinite
  // centre, and every normalized point would be NaN or infinite (found by fuzz_predict_request).
  if (!n.centre.allFinite())
    throw std::invalid_argument("normalization: the bounding box's centre is out of float range");
  return n;
}

void Normalization::apply_in_place(Eigen::Ref<Matrix3Xf> points) const {
  // A true division, not a multiplication by 1/scale: bit-identical to numpy's (v − c) / s.
  points = (points.colwise() - centre) / scale;
}

void Normalization::invert_in_place(Eigen::Ref<Matrix3Xf> normalized) const {
  normalized = (normalized * scale).colwise() + centre;
}

Matrix3Xf Normalization::apply(const Eigen::Ref<const Matrix3Xf>& points) const {
  Matrix3Xf out = points;
  apply_in_place(out);
  return out;
}

Matrix3Xf Normalization::invert(const Eigen::Ref<const Matrix3Xf>& normalized) const {
  Matrix3Xf out = normalized;
  invert_in_place(out);
  return out;
}

namespace {

void transform_bones(RiggedAsset& asset, const Normalization& n, bool forward) {
  for (Bone& bone : asset.bones) {
    Matrix3Xf t = bone.bind_world.block<3, 1>(0, 3);
    if (forward)
      n.apply_in_place(t);
    else
      n.invert_in_place(t);
    bone.bind_world.block<3, 1>(0, 3) = t;
  }
}

}  // namespace

Normalization normalize(RiggedAsset& asset, rig::StandardRig* rig) {
  const Normalization n = fit_normalization(asset.vertices);
  n.apply_in_place(asset.vertices);
  transform_bones(asset, n, true);
  if (rig) n.apply_in_place(rig->joints);
  return n;
}

void denormalize(const Normalization& n, RiggedAsset& asset, rig::StandardRig* rig) {
  n.invert_in_place(asset.vertices);
  transform_bones(asset, n, false);
  if (rig) n.invert_in_place(rig->joints);
}

}  // namespace autorig::mesh
