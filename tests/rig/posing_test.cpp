// Posing a StandardRig: FK, random poses, LBS with weight-sum normalization, re-posing.
#include "core/rig/posing.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <stdexcept>

namespace autorig::rig {
namespace {

using mesh::Matrix3Xf;

JointMatrix chain_skeleton() {
  JointMatrix j;
  for (int i = 0; i < kNumJoints; ++i)
    j.col(i) = Eigen::Vector3f(0.05f * i, 0.1f * (i % 3), 0.02f * i);
  return j;
}

Matrix3Xf random_vertices(Eigen::Index n, std::uint64_t seed) {
  nn::Rng rng(seed);
  Matrix3Xf v(3, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) v(c, i) = static_cast<float>(rng.uniform(-1, 1));
  return v;
}

Eigen::MatrixXf random_skin(Eigen::Index n, std::uint64_t seed) {
  nn::Rng rng(seed);
  Eigen::MatrixXf s(kNumJoints, n);
  for (Eigen::Index i = 0; i < s.size(); ++i) s(i) = static_cast<float>(rng.uniform());
  s.array().rowwise() /= s.colwise().sum().array();
  return s;
}

nn::Mat<float> root_rotation_only(const Eigen::Matrix3f& r0) {
  nn::Mat<float> r = identity_pose();
  r.middleCols(0, 3) = r0;
  return r;
}

TEST(Posing, IdentityPoseReturnsTheInput) {
  const Matrix3Xf v = random_vertices(40, 1);
  const Eigen::MatrixXf s = random_skin(40, 2);
  const Matrix3Xf posed = skin_vertices(v, s, chain_skeleton(), identity_pose());
  EXPECT_LT((posed - v).cwiseAbs().maxCoeff(), 1e-6f);
  EXPECT_EQ(posed_joints(chain_skeleton(), identity_pose()), chain_skeleton());
}

TEST(Posing, RootRotationTurnsEverythingAboutTheRoot) {
  // All weight on the hips, hips turned 90° about z: v' = R (v − p0) + p0, and every joint
  // turns about the root the same way.
  const Matrix3Xf v = random_vertices(10, 3);
  Eigen::MatrixXf s = Eigen::MatrixXf::Zero(kNumJoints, 10);
  s.row(0).setOnes();
  const JointMatrix j = chain_skeleton();
  const Eigen::Matrix3f r =
      Eigen::AngleAxisf(static_cast<float>(M_PI / 2), Eigen::Vector3f::UnitZ()).toRotationMatrix();
  const Matrix3Xf posed = skin_vertices(v, s, j, root_rotation_only(r));
  const Matrix3Xf expected = (r * (v.colwise() - j.col(0))).colwise() + j.col(0);
  EXPECT_LT((posed - expected).cwiseAbs().maxCoeff(), 1e-6f);
  const JointMatrix pj = posed_joints(j, root_rotation_only(r));
  const JointMatrix expected_j = (r * (j.colwise() - j.col(0))).colwise() + j.col(0);
  EXPECT_LT((pj - expected_j).cwiseAbs().maxCoeff(), 1e-6f);
}

TEST(Posing, PartScaleGrowsAPartAboutItsJointAndMovesItsSubtree) {
  // Left upper arm scaled 1.5: its vertices move away from it by 1.5, the joints below it
  // too, everything else stays.
  const Matrix3Xf v = random_vertices(12, 4);
  Eigen::MatrixXf s = Eigen::MatrixXf::Zero(kNumJoints, 12);
  s.row(kLUpperArm).leftCols(6).setOnes();
  s.row(kHips).rightCols(6).setOnes();
  std::array<float, kNumJoints> scales;
  scales.fill(1.0f);
  scales[kLUpperArm] = 1.5f;
  const JointMatrix j = chain_skeleton();
  const nn::Mat<float> pose = part_scale_pose(scales);
  const Matrix3Xf scaled = skin_vertices(v, s, j, pose);
  const Eigen::Vector3f a = j.col(kLUpperArm);
  const Matrix3Xf expected_arm = (1.5f * (v.leftCols(6).colwise() - a)).colwise() + a;
  EXPECT_LT((scaled.leftCols(6) - expected_arm).cwiseAbs().maxCoeff(), 1e-5f);
  EXPECT_LT((scaled.rightCols(6) - v.rightCols(6)).cwiseAbs().maxCoeff(), 1e-6f);
  const JointMatrix pj = posed_joints(j, pose);
  for (int k = 0; k < kNumJoints; ++k) {
    const bool below = k == kLLowerArm || k == kLHand;
    const float k_scale = below ? 1.5f : 1.0f;  // the expected position: a + k·(joint − a)
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(pj(c, k), a(c) + k_scale * (j(c, k) - a(c)), 1e-5f) << kJointNames[static_cast<std::size_t>(k)];
  }
  scales[kHead] = 0.0f;
  EXPECT_THROW(part_scale_pose(scales), std::invalid_argument);
  EXPECT_THROW(part_scale_pose(std::span<const float>(scales).first(3)), std::invalid_argument);
}

TEST(Posing, WeightsAreNormalizedByTheirSum) {
  // The competition divides by Σ skin: scaling a vertex's weights changes nothing.
  const Matrix3Xf v = random_vertices(20, 4);
  const Eigen::MatrixXf s = random_skin(20, 5);
  nn::Rng rng(6);
  const nn::Mat<float> pose = random_pose_degrees(30, rng);
  Eigen::MatrixXf scaled = s;
  for (Eigen::Index i = 0; i < 20; ++i) scaled.col(i) *= 0.25f + 0.1f * static_cast<float>(i);
  const Matrix3Xf a = skin_vertices(v, s, chain_skeleton(), pose);
  const Matrix3Xf b = skin_vertices(v, scaled, chain_skeleton(), pose);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-6f);
}

TEST(Posing, RandomPoseDegreesIsTheSeededCompetitionPose) {
  nn::Rng a(7), b(7);
  const nn::Mat<float> p = random_pose_degrees(30, a);
  ASSERT_EQ(p.rows(), 3);
  ASSERT_EQ(p.cols(), 3 * kNumJoints);
  // The same draws as lbs.h's random_pose in radians, rounded to float32.
  EXPECT_EQ(p, random_pose<double>(kNumJoints, 30 * M_PI / 180, b).cast<float>());
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Matrix3d r = p.middleCols(3 * i, 3).cast<double>();
    EXPECT_NEAR(r.determinant(), 1, 1e-6);
    EXPECT_LE(Eigen::AngleAxisd(r).angle(), std::sqrt(3.0) * M_PI / 6 + 1e-5);
  }
}

TEST(Posing, ForwardKinematicsComposesDownTheChain) {
  // Turning the spine (joint 1) moves its descendants (chest … arms, head) about it, and
  // leaves the hips and legs in place.
  const JointMatrix j = chain_skeleton();
  nn::Mat<float> r = identity_pose();
  const Eigen::Matrix3f turn = Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitX()).toRotationMatrix();
  r.middleCols(3, 3) = turn;
  const JointMatrix pj = posed_joints(j, r);
  for (int i : {0, 1, 14, 15, 16, 17, 18, 19, 20, 21}) EXPECT_EQ(pj.col(i), j.col(i)) << i;
  for (int i : {2, 3, 4, 5, 6, 9, 10, 13}) {
    const Eigen::Vector3f expected = turn * (j.col(i) - j.col(1)) + j.col(1);
    EXPECT_LT((pj.col(i) - expected).norm(), 1e-6f) << i;
  }
  const PoseTransforms<double> tf = forward_kinematics(j, r);
  EXPECT_LT((tf.global_rotation.middleCols(3 * 9, 3) - turn.cast<double>()).norm(), 1e-7);
}

TEST(Posing, ReposeMovesMeshAndJointsAndDropsSourceBones) {
  mesh::RiggedAsset asset;
  asset.vertices = random_vertices(12, 8);
  asset.bones.resize(3);
  asset.skin = Eigen::MatrixXf::Ones(3, 12) / 3;
  asset.skins = 1;
  StandardRig rig;
  rig.joints = chain_skeleton();
  rig.skin = random_skin(12, 9);
  nn::Rng rng(10);
  const nn::Mat<float> pose = random_pose_degrees(30, rng);
  const Matrix3Xf expected_v = skin_vertices(asset.vertices, rig.skin, rig.joints, pose);
  const JointMatrix expected_j = posed_joints(rig.joints, pose);
  const Eigen::MatrixXf skin_before = rig.skin;
  repose(asset, rig, pose);
  EXPECT_EQ(asset.vertices, expected_v);
  EXPECT_EQ(rig.joints, expected_j);
  EXPECT_EQ(rig.skin, skin_before);
  EXPECT_TRUE(asset.bones.empty());
  EXPECT_EQ(asset.skin.size(), 0);
  EXPECT_EQ(asset.warnings.size(), 1u);

  StandardRig bad = rig;
  bad.skin = random_skin(11, 1);
  EXPECT_THROW(repose(asset, bad, pose), std::invalid_argument);
  EXPECT_THROW(skin_vertices(asset.vertices, bad.skin, rig.joints, pose), std::invalid_argument);
  EXPECT_THROW(posed_joints(rig.joints, identity_pose(21)), std::invalid_argument);
}

}  // namespace
}  // namespace autorig::rig
