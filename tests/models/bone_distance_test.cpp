// BoneDistance (core/models/bone_distance.h): squared point-to-bone distances and their
// gradient to the joints.
#include "core/models/bone_distance.h"
#include "core/rig/skeleton.h"
#include "tests/gradcheck.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace autorig::models {
namespace {

using testing::random_matrix;
using M = nn::Mat<double>;
constexpr nn::Index J = rig::kNumJoints;

TEST(BoneDistance, NearestSegmentOfEachJoint) {
  M joints = M::Zero(3, J);
  for (nn::Index j = 0; j < J; ++j) joints(1, j) = -1.0 - j;  // far below: only the arm matters
  joints.col(rig::kLUpperArm) << 0, 0, 0;
  joints.col(rig::kLLowerArm) << 1, 0, 0;
  joints.col(rig::kLHand) << 1.5, 0, 0;
  M points(3, 3);
  points.col(0) << 0.5, 0.2, 0;   // beside the upper arm's bone: 0.2²
  points.col(1) << -0.3, 0, 0.4;  // beyond its start: 0.5²
  points.col(2) << 1.6, 0, 0;     // near the hand, a leaf: 0.1² from the joint itself
  BoneDistance<double> bones(rig::kParents);
  const M& d = bones.forward(points, joints, 1);
  ASSERT_EQ(d.rows(), J);
  ASSERT_EQ(d.cols(), 3);
  EXPECT_NEAR(d(rig::kLUpperArm, 0), 0.04, 1e-12);
  EXPECT_NEAR(d(rig::kLUpperArm, 1), 0.25, 1e-12);
  EXPECT_NEAR(d(rig::kLHand, 2), 0.01, 1e-12);
  EXPECT_NEAR(d(rig::kLLowerArm, 2), 0.01, 1e-12);  // its bone ends at the hand, 0.1 away
}

TEST(BoneDistance, GradientToTheJoints) {
  const M points = random_matrix(3, 2 * 9, 1);
  M joints = random_matrix(3, 2 * J, 2);
  const M r = random_matrix(J, 2 * 9, 3);
  BoneDistance<double> bones(rig::kParents);
  bones.forward(points, joints, 2);
  const M dj = bones.backward(r);
  auto loss = [&] { return (bones.forward(points, joints, 2).array() * r.array()).sum(); };
  testing::expect_gradient_ok(testing::check_gradient(loss, joints.data(), joints.size(), dj.data()), "joints");
}

TEST(BoneDistance, RejectsShapesThatDoNotFit) {
  BoneDistance<double> bones(rig::kParents);
  EXPECT_THROW(bones.forward(M::Zero(3, 8), M::Zero(3, J), 2), std::invalid_argument);
  EXPECT_THROW(bones.forward(M::Zero(2, 8), M::Zero(3, 2 * J), 2), std::invalid_argument);
  EXPECT_THROW(bones.backward(M::Zero(J, 8)), std::invalid_argument);
  const int bad[] = {-1, 2, 0};
  EXPECT_THROW(BoneDistance<double>{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace autorig::models
