// Joints re-centred in the mesh's section across their bone (core/predict/section_centring.h),
// on an open cylinder standing in for a forearm along x.
#include "core/predict/section_centring.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace autorig::predict {
namespace {

constexpr float kRadius = 0.05f;
const Eigen::Vector3f kAxisPoint(0, 0.3f, 0.1f);  // the cylinder's axis: this point + t·x

struct Mesh {
  mesh::Matrix3Xf vertices;
  mesh::Matrix3Xi faces;
};

// A tube around the axis for x in [0, 1]: `around` × `along` quads, two triangles each (the
// default's quads 0.2 long: a low-poly forearm, every cut crossing a face's middle).
Mesh tube(int around = 16, int along = 5) {
  mesh::Matrix3Xf v(3, around * (along + 1));
  for (int i = 0; i <= along; ++i)
    for (int k = 0; k < around; ++k) {
      const double a = 2 * std::numbers::pi * k / around;
      v.col(i * around + k) = kAxisPoint + Eigen::Vector3f(static_cast<float>(i) / along, kRadius * static_cast<float>(std::cos(a)),
                                                           kRadius * static_cast<float>(std::sin(a)));
    }
  mesh::Matrix3Xi f(3, 2 * around * along);
  for (int i = 0; i < along; ++i)
    for (int k = 0; k < around; ++k) {
      const int a = i * around + k, b = i * around + (k + 1) % around, c = a + around, d = b + around;
      f.col(2 * (i * around + k)) << a, b, d;
      f.col(2 * (i * around + k) + 1) << a, d, c;
    }
  return {v, f};
}

// A skeleton whose left forearm lies on the tube's axis: l_lower_arm at x 0.4, l_hand at x 0.8.
Eigen::Matrix3Xf arm_on_axis() {
  Eigen::Matrix3Xf j = Eigen::Matrix3Xf::Zero(3, rig::kNumJoints);
  j.col(rig::kLUpperArm) = kAxisPoint;
  j.col(rig::kLLowerArm) = kAxisPoint + Eigen::Vector3f(0.4f, 0, 0);
  j.col(rig::kLHand) = kAxisPoint + Eigen::Vector3f(0.8f, 0, 0);
  return j;
}

TEST(SectionCentring, MovesAnOffAxisJointToTheAxisAcrossTheBoneOnly) {
  const Mesh m = tube();
  Eigen::Matrix3Xf joints = arm_on_axis();
  joints.col(rig::kLHand) += Eigen::Vector3f(0, 0.02f, -0.015f);  // inside the tube, off its axis
  const Eigen::Matrix3Xf before = joints;
  centre_joints_in_sections(m.vertices, m.faces, joints, {.joints = {rig::kLHand}});
  EXPECT_NEAR(joints(1, rig::kLHand), kAxisPoint.y(), 1e-4f);
  EXPECT_NEAR(joints(2, rig::kLHand), kAxisPoint.z(), 1e-4f);
  // Along the bone: kept, up to the tilt of the bone into the hand (0.025 / 0.4) the first
  // slab had: 0.025 · sin(0.0625) = 0.0016.
  EXPECT_NEAR(joints(0, rig::kLHand), before(0, rig::kLHand), 2e-3f);
  joints.col(rig::kLHand) = before.col(rig::kLHand);
  EXPECT_TRUE(joints.isApprox(before)) << "only the named joint moves";
}

TEST(SectionCentring, AJointWhosePlaneMissesTheMeshStaysPut) {
  const Mesh m = tube();
  Eigen::Matrix3Xf joints = arm_on_axis();
  joints.col(rig::kLHand) = kAxisPoint + Eigen::Vector3f(1.5f, 0.01f, 0);  // past the tube's end
  const Eigen::Matrix3Xf before = joints;
  centre_joints_in_sections(m.vertices, m.faces, joints, {.joints = {rig::kLHand}});
  EXPECT_TRUE(joints.isApprox(before));
}

TEST(SectionCentring, TheRingRadiusFollowsTheBone) {
  // A ring radius under the tube's (0.4 · 0.1 = 0.04 < 0.05) finds no surface: nothing moves.
  const Mesh m = tube();
  Eigen::Matrix3Xf joints = arm_on_axis();
  joints.col(rig::kLHand) += Eigen::Vector3f(0, 0.005f, 0);
  const Eigen::Matrix3Xf before = joints;
  centre_joints_in_sections(m.vertices, m.faces, joints, {.joints = {rig::kLHand}, .radius_fraction = 0.1});
  EXPECT_TRUE(joints.isApprox(before));
  centre_joints_in_sections(m.vertices, m.faces, joints, {.joints = {rig::kLHand}, .radius_fraction = 0.3});
  EXPECT_NEAR(joints(1, rig::kLHand), kAxisPoint.y(), 1e-3f);
}

TEST(SectionCentring, ParsesJointNames) {
  EXPECT_EQ(parse_section_joints("r_hand,l_hand,neck,l_hand"),
            (std::vector<int>{rig::kNeck, rig::kLHand, rig::kRHand}));
  EXPECT_TRUE(parse_section_joints("").empty());
  EXPECT_THROW(parse_section_joints("l_hand,wrist"), std::invalid_argument);
  EXPECT_THROW(parse_section_joints("hips"), std::invalid_argument);  // no bone into the root
}

}  // namespace
}  // namespace autorig::predict
