#include "core/rig/posing.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace autorig::rig {

nn::Mat<float> identity_pose(nn::Index joints) {
  if (joints <= 0) throw std::invalid_argument("identity_pose: joints must be positive");
  nn::Mat<float> r(3, 3 * joints);
  for (nn::Index i = 0; i < joints; ++i) r.middleCols(3 * i, 3).setIdentity();
  return r;
}

nn::Mat<float> random_pose_degrees(double angle_deg, nn::Rng& rng, nn::Index joints) {
  // Rodrigues in double, then rounded to float32 like get_random_matrix_basis's astype.
  return random_pose<double>(joints, angle_deg * std::numbers::pi / 180.0, rng).cast<float>();
}

PoseTransforms<double> forward_kinematics(const JointMatrix& joints,
                                          const nn::Mat<float>& rotations) {
  PoseTransforms<double> tf;
  const nn::Mat<double> p = joints.cast<double>();
  const nn::Mat<double> r = rotations.cast<double>();
  pose_transforms<double>(p, r, kParents, &tf);
  return tf;
}

JointMatrix posed_joints(const JointMatrix& joints, const nn::Mat<float>& rotations) {
  return forward_kinematics(joints, rotations).posed_joints.cast<float>();
}

nn::Mat<float> part_scale_pose(std::span<const float> scales) {
  if (scales.size() != static_cast<std::size_t>(kNumJoints))
    throw std::invalid_argument("part_scale_pose: needs " + std::to_string(kNumJoints) + " scales, got " +
                                std::to_string(scales.size()));
  nn::Mat<float> pose = identity_pose();
  for (int i = 0; i < kNumJoints; ++i) {
    const float s = scales[static_cast<std::size_t>(i)];
    if (!(s > 0) || !std::isfinite(s))
      throw std::invalid_argument("part_scale_pose: scale of joint " + std::to_string(i) + " must be finite and > 0");
    pose.middleCols(3 * i, 3) *= s;
  }
  return pose;
}

mesh::Matrix3Xf skin_vertices(const mesh::Matrix3Xf& rest,
                              const Eigen::Ref<const mesh::MatrixXf>& skin,
                              const JointMatrix& joints, const nn::Mat<float>& rotations) {
  if (skin.rows() != kNumJoints || skin.cols() != rest.cols())
    throw std::invalid_argument("skin_vertices: skin must be 22x" + std::to_string(rest.cols()) +
                                ", got " + std::to_string(skin.rows()) + "x" +
                                std::to_string(skin.cols()));
  LinearBlendSkinning<double> lbs(kParents);
  const nn::Mat<double> v = rest.cast<double>();
  const nn::Mat<double> s = skin.cast<double>();
  const nn::Mat<double> p = joints.cast<double>();
  const nn::Mat<double> r = rotations.cast<double>();
  return lbs.forward(v, s, p, r).cast<float>();
}

void repose(mesh::RiggedAsset& asset, StandardRig& rig, const nn::Mat<float>& rotations) {
  if (rig.skin.rows() != kNumJoints || rig.skin.cols() != asset.vertex_count())
    throw std::invalid_argument(
        "repose: rig skin must be 22x" + std::to_string(asset.vertex_count()) + ", got " +
        std::to_string(rig.skin.rows()) + "x" + std::to_string(rig.skin.cols()));
  // Both from the rest pose, before either changes.
  mesh::Matrix3Xf posed = skin_vertices(asset.vertices, rig.skin, rig.joints, rotations);
  rig.joints = posed_joints(rig.joints, rotations);
  asset.vertices = std::move(posed);
  if (!asset.bones.empty() || asset.skin.size() > 0) {
    asset.bones.clear();
    asset.skin.resize(0, 0);
    asset.skins = 0;
    asset.warnings.push_back("reposed: source bones dropped (they describe the old bind pose)");
  }
}

}  // namespace autorig::rig
