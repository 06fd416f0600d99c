// Normalization to the competition's [−1, 1] cube and back.
#include "core/mesh/normalize.h"

#include "core/nn/rng.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace autorig::mesh {
namespace {

Matrix3Xf box_vertices() {
  // x in [0, 4], y in [0, 2], z in [0, 1] plus interior points.
  Matrix3Xf v(3, 4);
  v << 0, 4, 1, 2,    //
      0, 2, 1, 0.5f,  //
      0, 1, 0.5f, 0.25f;
  return v;
}

TEST(Normalize, CompetitionCentreAndScale) {
  const Normalization n = fit_normalization(box_vertices());
  EXPECT_EQ(n.centre, Eigen::Vector3f(2, 1, 0.5f));
  EXPECT_EQ(n.scale, 2.0f);  // largest extent 4, halved
  const Matrix3Xf out = n.apply(box_vertices());
  EXPECT_EQ(out.col(0), Eigen::Vector3f(-1, -0.5f, -0.25f));
  EXPECT_EQ(out.col(1), Eigen::Vector3f(1, 0.5f, 0.25f));
  // The longest axis spans exactly [−1, 1].
  EXPECT_EQ(out.row(0).minCoeff(), -1.0f);
  EXPECT_EQ(out.row(0).maxCoeff(), 1.0f);
}

TEST(Normalize, RoundTrip) {
  nn::Rng rng(3);
  Matrix3Xf v(3, 500);
  for (Eigen::Index i = 0; i < v.cols(); ++i)
    v.col(i) = Eigen::Vector3f(static_cast<float>(rng.uniform(-30, 50)),
                               static_cast<float>(rng.uniform(100, 280)),
                               static_cast<float>(rng.uniform(-5, 5)));
  const Normalization n = fit_normalization(v);
  const Matrix3Xf u = n.apply(v);
  EXPECT_LE(u.cwiseAbs().maxCoeff(), 1.0f);
  EXPECT_FLOAT_EQ(u.row(1).maxCoeff() - u.row(1).minCoeff(), 2.0f);  // y is the longest axis
  const Matrix3Xf back = n.invert(u);
  EXPECT_LT((back - v).cwiseAbs().maxCoeff(), 1e-4f);  // float rounding at |x| ≤ 280
}

TEST(Normalize, AssetBonesAndJointsGetTheSameTransform) {
  RiggedAsset asset;
  asset.vertices = box_vertices();
  asset.bones.resize(1);
  asset.bones[0].bind_world.block<3, 1>(0, 3) = Eigen::Vector3f(4, 2, 1);
  asset.bones[0].bind_world(0, 0) = 0.5f;  // rotation/scale part is kept
  rig::StandardRig r;
  r.joints.col(3) = Eigen::Vector3f(2, 1, 0.5f);
  r.joints.col(4) = Eigen::Vector3f(0, 0, 0);
  const RiggedAsset original = asset;
  const rig::StandardRig original_rig = r;
  const Normalization n = normalize(asset, &r);
  EXPECT_EQ(asset.vertices, n.apply(original.vertices));
  EXPECT_EQ(r.joints.col(3), Eigen::Vector3f(0, 0, 0));
  EXPECT_EQ(r.joints.col(4), Eigen::Vector3f(-1, -0.5f, -0.25f));
  EXPECT_EQ(Eigen::Vector3f(asset.bones[0].bind_world.block<3, 1>(0, 3)),
            Eigen::Vector3f(1, 0.5f, 0.25f));
  EXPECT_EQ(asset.bones[0].bind_world(0, 0), 0.5f);
  denormalize(n, asset, &r);
  EXPECT_LT((asset.vertices - original.vertices).cwiseAbs().maxCoeff(), 1e-6f);
  EXPECT_LT((r.joints - original_rig.joints).cwiseAbs().maxCoeff(), 1e-6f);
  EXPECT_LT((asset.bones[0].bind_world - original.bones[0].bind_world).cwiseAbs().maxCoeff(),
            1e-6f);
}

TEST(Normalize, DegenerateInputIsRejected) {
  EXPECT_THROW(fit_normalization(Matrix3Xf(3, 0)), std::invalid_argument);
  EXPECT_THROW(fit_normalization(Matrix3Xf::Ones(3, 5)), std::invalid_argument);  // one point
  Matrix3Xf v = box_vertices();
  v(1, 2) = std::nanf("");
  EXPECT_THROW(fit_normalization(v), std::invalid_argument);
  v(1, 2) = INFINITY;
  EXPECT_THROW(fit_normalization(v), std::invalid_argument);
}

// A finite extent whose centre overflows: (1e38 + 3e38) / 2 is infinite in float, and every
// normalized point NaN.  It used to be accepted (and a faceless cloud like it was admitted).
TEST(Normalize, ACentreBeyondFloatRangeIsRejected) {
  Matrix3Xf v = box_vertices();
  v.row(0).setConstant(1e38f);
  v(0, 0) = 3e38f;
  EXPECT_THROW(fit_normalization(v), std::invalid_argument);
  v.row(0) *= -1.f;
  EXPECT_THROW(fit_normalization(v), std::invalid_argument);
  v.row(0).setConstant(1e38f);
  v(0, 0) = 2e38f;  // the centre 1.5e38 fits
  const Normalization n = fit_normalization(v);
  EXPECT_TRUE(n.apply(v).allFinite());
}

}  // namespace
}  // namespace autorig::mesh
