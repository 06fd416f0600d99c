// Skin for every vertex from sampled points: k-nearest inverse-distance, as the baseline.
#include "core/mesh/skin_transfer.h"

#include "core/mesh/sampler.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace autorig::mesh {
namespace {

// Three points on the x axis at 0, 1, 3 with one-hot skins on joints 0, 1, 2.
struct Line {
  Matrix3Xf points{3, 3};
  MatrixXf skin = MatrixXf::Zero(22, 3);
  Line() {
    points << 0, 1, 3, 0, 0, 0, 0, 0, 0;
    for (int i = 0; i < 3; ++i) skin(i, i) = 1;
  }
};

TEST(SkinTransfer, InverseDistanceOfTheThreeNearest) {
  const Line l;
  Matrix3Xf v(3, 1);
  v << 0.5f, 0, 0;  // distances 0.5, 0.5, 2.5
  const MatrixXf s = transfer_skin(l.points, l.skin, v);
  const double w0 = 1 / (0.5 + 1e-6), w2 = 1 / (2.5 + 1e-6), sum = 2 * w0 + w2;
  EXPECT_NEAR(s(0, 0), w0 / sum, 1e-7);
  EXPECT_NEAR(s(1, 0), w0 / sum, 1e-7);
  EXPECT_NEAR(s(2, 0), w2 / sum, 1e-7);
  EXPECT_NEAR(s.col(0).sum(), 1.0f, 1e-6f);
}

TEST(SkinTransfer, ExactAtSampledPoints) {
  // Sample a mesh, then transfer back to the vertices the sampler copied.
  Matrix3Xf v(3, 8);
  v << 0, 1, 0, 1, 0, 1, 0, 1,  //
      0, 0, 1, 1, 0, 0, 1, 1,   //
      0, 0, 0, 0, 1, 1, 1, 1;
  Matrix3Xi f(3, 4);
  f << 0, 0, 4, 4, 1, 3, 5, 7, 3, 2, 7, 6;
  MatrixXf skin = MatrixXf::Zero(22, 8);
  for (int i = 0; i < 8; ++i) {
    skin(i, i) = 0.75f;
    skin(21 - i, i) = 0.25f;
  }
  nn::Rng rng(1);
  const SampledCloud c = sample_mixed(v, f, &skin, {64, 8}, rng);
  SkinTransferOptions snap;
  snap.snap_coincident = true;
  const MatrixXf exact = transfer_skin(c.points, c.skin, v, snap);
  EXPECT_EQ(exact, skin);  // bit for bit
  // The baseline's formula still mixes in the other neighbours with weight ≤ eps·Σ 1/d:
  // here within 1e-4 of the sampled skin.
  const MatrixXf baseline = transfer_skin(c.points, c.skin, v);
  EXPECT_LT((baseline - skin).cwiseAbs().maxCoeff(), 1e-4f);
  EXPECT_GT((baseline - skin).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(SkinTransfer, FewerPointsThanNeighbours) {
  const Line l;
  Matrix3Xf v(3, 1);
  v << 2, 0, 0;
  SkinTransferOptions one;
  one.k = 1;
  EXPECT_EQ(transfer_skin(l.points, l.skin, v, one).col(0), l.skin.col(1));  // nearest only
  SkinTransferOptions many;
  many.k = 10;  // clamped to the 3 points
  EXPECT_NEAR(transfer_skin(l.points, l.skin, v, many).col(0).sum(), 1.0f, 1e-6f);
}

TEST(SkinTransfer, BadInputIsRejected) {
  const Line l;
  EXPECT_THROW(transfer_skin(Matrix3Xf(3, 0), MatrixXf(22, 0), l.points), std::invalid_argument);
  EXPECT_THROW(transfer_skin(l.points, l.skin.leftCols(2), l.points), std::invalid_argument);
  SkinTransferOptions zero;
  zero.k = 0;
  EXPECT_THROW(transfer_skin(l.points, l.skin, l.points, zero), std::invalid_argument);
  SkinTransferOptions bad_prune;
  bad_prune.max_influences = -1;
  EXPECT_THROW(transfer_skin(l.points, l.skin, l.points, bad_prune), std::invalid_argument);
  bad_prune.max_influences = 0;
  bad_prune.min_weight = 1.0;
  EXPECT_THROW(transfer_skin(l.points, l.skin, l.points, bad_prune), std::invalid_argument);
}

TEST(SkinTransfer, PruningKeepsTheLargestAndRescales) {
  MatrixXf skin(5, 3);
  skin.col(0) << 0.5f, 0.2f, 0.15f, 0.1f, 0.05f;  // max 2: 0.5, 0.2 → 5/7, 2/7
  skin.col(1) << 0.05f, 0.05f, 0.9f, 0.0f, 0.0f;  // min 0.1: only 0.9 → 1
  skin.col(2) << 0.2f, 0.2f, 0.2f, 0.2f, 0.2f;    // max 2 of five ties: two of 0.5
  prune_skin(skin, 2, 0.1);
  EXPECT_NEAR(skin(0, 0), 5.0f / 7, 1e-6f);
  EXPECT_NEAR(skin(1, 0), 2.0f / 7, 1e-6f);
  EXPECT_EQ(skin.col(0).tail(3).sum(), 0.0f);
  EXPECT_NEAR(skin(2, 1), 1.0f, 1e-6f);
  EXPECT_EQ((skin.col(1).array() > 0).count(), 1);
  EXPECT_EQ((skin.col(2).array() > 0).count(), 2);
  EXPECT_NEAR(skin.col(2).sum(), 1.0f, 1e-6f);
  MatrixXf flat = MatrixXf::Constant(5, 1, 0.2f);  // all below 0.25 of the sum: the largest stays
  prune_skin(flat, 0, 0.25);
  EXPECT_EQ((flat.array() > 0).count(), 1);
  EXPECT_NEAR(flat.sum(), 1.0f, 1e-6f);
}

}  // namespace
}  // namespace autorig::mesh
