#include "core/synth/humanoid.h"

#include "core/rig/lbs.h"
#include "core/synth/body_parts.h"
#include "core/synth/field.h"
#include "core/synth/pose.h"
#include "core/synth/weights.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

namespace autorig::synth {
namespace {

constexpr int J = rig::kNumJoints;

bool outside(std::int64_t n, const SynthOptions& o) {
  return (o.min_vertices > 0 && n < o.min_vertices) || (o.max_vertices > 0 && n > o.max_vertices);
}

}  // namespace

SyntheticCharacter HumanoidGenerator::generate(std::uint64_t seed) {
  // Independent streams, so a change in one stage does not reshuffle the others.
  nn::Rng seeds(seed);
  nn::Rng body_rng(seeds.next_u64()), pose_rng(seeds.next_u64()), grid_rng(seeds.next_u64());

  SyntheticCharacter out;
  out.proportions = sample_proportions(body_rng, options_.rest_pose, options_.clothing);
  const Proportions& p = out.proportions;
  const JointMatrix rest = rest_joints(p);
  std::vector<Primitive> prims = build_body(p, rest);

  out.posed = pose_rng.uniform() < options_.pose_probability;
  const nn::Mat<double> rotations =
      random_pose(rest, options_.pose_angle_deg * std::numbers::pi / 180.0, pose_rng);
  JointMatrix joints = rest;
  std::array<Mat3, J> frame_rotation;
  frame_rotation.fill(Mat3::Identity());
  if (out.posed) {
    rig::PoseTransforms<double> tf;
    const nn::Mat<double> rest_dyn = rest;
    rig::pose_transforms<double>(rest_dyn, rotations, rig::kParents, &tf);
    for (Primitive& prim : prims) {
      const Mat3 G = tf.global_rotation.middleCols(3 * prim.joint, 3);
      const Vec3 c = tf.skinning.col(prim.joint).segment(9, 3);
      prim = transformed(prim, G, c);
    }
    joints = tf.posed_joints;
    for (int j = 0; j < J; ++j) frame_rotation[j] = tf.global_rotation.middleCols(3 * j, 3);
  }
  out.primitives = static_cast<int>(prims.size());

  const double cells = options_.cells_per_height > 0.0 ? options_.cells_per_height
                                                       : grid_rng.uniform(95.0, 140.0);
  double cell = p.height / cells;
  for (int attempt = 0;; ++attempt) {
    evaluate_field(prims, cell, &grid_);
    marching_cubes(grid_, 0.0f, &soup_, &mc_);
    const auto n = static_cast<std::int64_t>(soup_.vertex_count());
    if (!outside(n, options_) || attempt == 3) break;
    // The vertex count scales like 1 / cell²; aim inside the bounds with some room.
    const double lo = options_.min_vertices > 0 ? 1.15 * options_.min_vertices : 0.0;
    const double hi = options_.max_vertices > 0 ? 0.85 * options_.max_vertices : 1e18;
    const double target = std::clamp(static_cast<double>(n), lo, hi);
    cell *= std::sqrt(std::max(n, std::int64_t{1}) / target);
  }
  out.cell = cell;

  mesh::RiggedAsset& a = out.asset;
  a.source = "synth:" + std::to_string(seed);
  const auto V = static_cast<Eigen::Index>(soup_.vertex_count());
  const auto F = static_cast<Eigen::Index>(soup_.triangle_count());
  a.vertices = Eigen::Map<const mesh::Matrix3Xf>(soup_.positions.data(), 3, V);
  a.faces = Eigen::Map<const mesh::Matrix3Xi>(soup_.indices.data(), 3, F);
  a.parts.push_back({"body", 0, V, 0, F, {}});
  a.bones.resize(J);
  for (int j = 0; j < J; ++j) {
    mesh::Bone& b = a.bones[j];
    b.name = std::string(rig::kJointNames[j]);
    b.parent = rig::kParents[j];
    b.bind_world.setIdentity();
    b.bind_world.topLeftCorner<3, 3>() = frame_rotation[j].cast<float>();
    b.bind_world.topRightCorner<3, 1>() = joints.col(j).cast<float>();
  }
  WeightOptions w;
  w.sigma = options_.weight_sigma * p.body();
  a.skin = skin_weights(prims, a.vertices, w);
  a.skins = 1;

  out.rig.joints = joints.cast<float>();
  out.rig.skin = a.skin;
  for (int j = 0; j < J; ++j) out.rig.source_bone[j] = std::string(rig::kJointNames[j]);
  return out;
}

SyntheticCharacter generate_humanoid(std::uint64_t seed, const SynthOptions& options) {
  HumanoidGenerator generator(options);
  return generator.generate(seed);
}

}  // namespace autorig::synth
