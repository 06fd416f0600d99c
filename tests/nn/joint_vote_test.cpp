// JointVote: the softmax-weighted votes of the points (core/nn/joint_vote.h).
#include "core/nn/joint_vote.h"
#include "tests/gradcheck.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace autorig::nn {
namespace {

using testing::random_matrix;
using M = Mat<double>;

TEST(JointVote, MatchesTheFormulaPerSample) {
  const Index J = 3, S = 4, B = 2;
  const M votes = random_matrix(4 * J, B * S, 1, 2.0);
  const M xyz = random_matrix(3, B * S, 2);
  JointVote<double> vote;
  const M& joints = vote.forward(votes, xyz, B);
  ASSERT_EQ(joints.rows(), 3);
  ASSERT_EQ(joints.cols(), B * J);
  for (Index b = 0; b < B; ++b)
    for (Index j = 0; j < J; ++j) {
      double total = 0;
      Eigen::Vector3d expected = Eigen::Vector3d::Zero();
      for (Index s = 0; s < S; ++s) total += std::exp(votes(j, b * S + s));
      for (Index s = 0; s < S; ++s) {
        const double w = std::exp(votes(j, b * S + s)) / total;
        EXPECT_NEAR(vote.weights()(j, b * S + s), w, 1e-12);
        expected += w * (xyz.col(b * S + s) + votes.block(J + 3 * j, b * S + s, 3, 1));
      }
      EXPECT_LT((joints.col(b * J + j) - expected).norm(), 1e-12) << "sample " << b << " joint " << j;
    }
}

TEST(JointVote, FollowsATranslationOfThePoints) {
  const M votes = random_matrix(4 * 22, 2 * 16, 3);
  const M xyz = random_matrix(3, 2 * 16, 4);
  const Eigen::Vector3d shift(0.3, -1.2, 0.05);
  const M moved = xyz.colwise() + shift;
  JointVote<double> a, b;
  const M expected = a.forward(votes, xyz, 2).colwise() + shift;
  EXPECT_LT((b.forward(votes, moved, 2) - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(JointVote, RejectsShapesThatDoNotFit) {
  JointVote<double> vote;
  EXPECT_THROW(vote.forward(M::Zero(10, 8), M::Zero(3, 8), 2), std::invalid_argument);  // 10 % 4
  EXPECT_THROW(vote.forward(M::Zero(8, 8), M::Zero(3, 6), 2), std::invalid_argument);   // columns
  EXPECT_THROW(vote.forward(M::Zero(8, 9), M::Zero(3, 9), 2), std::invalid_argument);   // batch
  EXPECT_THROW(vote.backward(M::Zero(3, 4)), std::invalid_argument);                    // no forward
}

}  // namespace
}  // namespace autorig::nn
