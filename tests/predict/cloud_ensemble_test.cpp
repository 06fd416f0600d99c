// Test-time resampling (core/predict/cloud_ensemble.h): K clouds a mesh in one batch of K·B,
// the joints averaged per mesh, the skin run per cloud against its mesh's joints; checked
// with stand-in models whose outputs are known functions of their input.
#include "core/predict/cloud_ensemble.h"

#include "core/predict/mirror_average.h"
#include "core/rig/skeleton.h"
#include "tests/gradcheck.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace autorig::predict {
namespace {

using nn::Index;
using M = nn::Mat<double>;
constexpr Index J = rig::kNumJoints;

// Joint j of sample b = the mean of the sample's points + j·(1, 2, 3): sees every cloud.
class MeanPlusJoint final : public models::SkeletonModel<double> {
 public:
  MeanPlusJoint() : SkeletonModel<double>(models::ModelConfig{}) {}
  const M& forward(const M& points, Index batch, nn::Mode) override {
    const Index n = points.cols() / batch;
    last_batch = batch;
    out_.resize(3, batch * J);
    for (Index b = 0; b < batch; ++b)
      for (Index j = 0; j < J; ++j)
        out_.col(b * J + j) = points.middleCols(b * n, n).rowwise().mean() + static_cast<double>(j) * step;
    return out_;
  }
  void backward(const M&) override {}
  const M step = (M(3, 1) << 1, 2, 3).finished();
  Index last_batch = 0;
  M out_;
};

// Skin of point p of sample b: one-hot on the joint whose x is nearest the point's x, so a
// cloud bound to the wrong mesh's joints is seen.
class NearestXSkin final : public models::SkinModel<double> {
 public:
  NearestXSkin() : SkinModel<double>(models::ModelConfig{}) {}
  const M& forward(const M& points, const M& joints, Index batch, nn::Mode) override {
    const Index n = points.cols() / batch;
    out_.setZero(J, points.cols());
    for (Index b = 0; b < batch; ++b)
      for (Index p = 0; p < n; ++p) {
        Index best = 0;
        (joints.row(0).segment(b * J, J).array() - points(0, b * n + p)).abs().minCoeff(&best);
        out_(best, b * n + p) = 1;
      }
    return out_;
  }
  const M& backward(const M&) override { return out_; }
  M out_;
};

TEST(CloudEnsemble, SkeletonAveragesEachMeshsClouds) {
  MeanPlusJoint inner;
  CloudEnsembleSkeleton<double> ensemble(inner, 3);
  const Index B = 2, K = 3, N = 4;
  const M points = testing::random_matrix(3, B * K * N, 1);
  const M joints = ensemble.forward(points, B, nn::Mode::kInfer);
  EXPECT_EQ(inner.last_batch, B * K);
  ASSERT_EQ(joints.cols(), B * J);
  for (Index b = 0; b < B; ++b) {
    // The mean of K per-cloud means of N points = the mean of the mesh's K·N points.
    const M mean = points.middleCols(b * K * N, K * N).rowwise().mean();
    for (Index j = 0; j < J; ++j)
      EXPECT_LT((joints.col(b * J + j) - mean - static_cast<double>(j) * inner.step).norm(), 1e-12)
          << "mesh " << b << " joint " << j;
  }
  EXPECT_THROW(ensemble.backward(joints), std::logic_error);
}

TEST(CloudEnsemble, OneCloudIsTheInnerModel) {
  MeanPlusJoint inner;
  CloudEnsembleSkeleton<double> ensemble(inner, 1);
  const M points = testing::random_matrix(3, 2 * 5, 2);
  const M direct = inner.forward(points, 2, nn::Mode::kInfer);
  EXPECT_EQ(ensemble.forward(points, 2, nn::Mode::kInfer), direct);
}

TEST(CloudEnsemble, SkinRunsEveryCloudAgainstItsMeshsJoints) {
  NearestXSkin inner;
  CloudEnsembleSkin<double> ensemble(inner, 2);
  const Index B = 2, K = 2, N = 3;
  const M points = testing::random_matrix(3, B * K * N, 3);
  M joints = testing::random_matrix(3, B * J, 4);
  joints.middleCols(J, J).array() += 10.0;  // mesh 1's joints far from mesh 0's
  const M skin = ensemble.forward(points, joints, B, nn::Mode::kInfer);
  ASSERT_EQ(skin.rows(), J);
  ASSERT_EQ(skin.cols(), B * K * N);
  for (Index b = 0; b < B; ++b)
    for (Index k = 0; k < K; ++k) {
      const M one = inner.forward(points.middleCols((b * K + k) * N, N), joints.middleCols(b * J, J), 1,
                                  nn::Mode::kInfer);
      EXPECT_EQ(M(skin.middleCols((b * K + k) * N, N)), one) << "mesh " << b << " cloud " << k;
    }
}

TEST(CloudEnsemble, ComposesWithTheMirror) {
  MeanPlusJoint inner;
  MirrorAveragedSkeleton<double> mirrored(inner);
  CloudEnsembleSkeleton<double> ensemble(mirrored, 2);
  const M points = testing::random_matrix(3, 1 * 2 * 6, 5);
  const M joints = ensemble.forward(points, 1, nn::Mode::kInfer);
  EXPECT_EQ(inner.last_batch, 4);  // 2 clouds, each with its mirror image
  ASSERT_EQ(joints.cols(), J);
  EXPECT_TRUE(joints.allFinite());
}

TEST(CloudEnsemble, RefusesBadShapes) {
  MeanPlusJoint inner;
  EXPECT_THROW(CloudEnsembleSkeleton<double>(inner, 0), std::invalid_argument);
  NearestXSkin skin;
  CloudEnsembleSkin<double> ensemble(skin, 2);
  EXPECT_THROW(ensemble.forward(testing::random_matrix(3, 8, 6), testing::random_matrix(3, J + 1, 7), 1,
                                nn::Mode::kInfer),
               std::invalid_argument);
}

}  // namespace
}  // namespace autorig::predict
