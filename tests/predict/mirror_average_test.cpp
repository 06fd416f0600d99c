// Test-time symmetry (core/predict/mirror_average.h): the mirror's output carried back and
// averaged, checked with stand-in models whose outputs are known functions of the input.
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

// Joint j of sample b = the sample's first point + a fixed per-joint offset: sees the mirror.
class FirstPointPlusOffset final : public models::SkeletonModel<double> {
 public:
  FirstPointPlusOffset() : SkeletonModel<double>(models::ModelConfig{}), offsets_(testing::random_matrix(3, J, 5)) {}
  const M& forward(const M& points, Index batch, nn::Mode) override {
    const Index n = points.cols() / batch;
    out_.resize(3, batch * J);
    for (Index b = 0; b < batch; ++b) out_.middleCols(b * J, J) = offsets_.colwise() + points.col(b * n);
    return out_;
  }
  void backward(const M&) override {}
  M offsets_, out_;
};

// Skin: a softmax over joints of (joint x) · (point x): sees both the points and the joints.
class XProductSkin final : public models::SkinModel<double> {
 public:
  XProductSkin() : SkinModel<double>(models::ModelConfig{}) {}
  const M& forward(const M& points, const M& joints, Index batch, nn::Mode) override {
    const Index n = points.cols() / batch;
    out_.resize(J, points.cols());
    for (Index b = 0; b < batch; ++b)
      for (Index p = 0; p < n; ++p) {
        auto col = out_.col(b * n + p);
        for (Index j = 0; j < J; ++j) col(j) = std::exp(joints(0, b * J + j) * points(0, b * n + p) + 0.1 * j);
        col /= col.sum();
      }
    return out_;
  }
  const M& backward(const M&) override { return out_; }
  M out_;
};

TEST(MirrorAverage, SkeletonAveragesTheMirrorCarriedBack) {
  FirstPointPlusOffset inner;
  MirrorAveragedSkeleton<double> averaged(inner);
  const M points = testing::random_matrix(3, 2 * 4, 1);  // B = 2, N = 4
  const M joints = averaged.forward(points, 2, nn::Mode::kInfer);
  ASSERT_EQ(joints.cols(), 2 * J);
  for (Index b = 0; b < 2; ++b)
    for (Index j = 0; j < J; ++j) {
      const Index m = rig::kMirrorJoint[static_cast<std::size_t>(j)];
      Eigen::Vector3d mirrored = points.col(b * 4) ;
      mirrored.x() = -mirrored.x();
      Eigen::Vector3d back = mirrored + inner.offsets_.col(m);
      back.x() = -back.x();
      const Eigen::Vector3d expected = 0.5 * (points.col(b * 4) + inner.offsets_.col(j) + back);
      EXPECT_LT((joints.col(b * J + j) - expected).norm(), 1e-12) << "sample " << b << " joint " << j;
    }
  EXPECT_THROW(averaged.backward(joints), std::logic_error);
}

TEST(MirrorAverage, SkinAveragesTheMirrorWithRowsSwapped) {
  XProductSkin inner;
  MirrorAveragedSkin<double> averaged(inner);
  const M points = testing::random_matrix(3, 2 * 5, 2);
  const M joints = testing::random_matrix(3, 2 * J, 3);
  const M skin = averaged.forward(points, joints, 2, nn::Mode::kInfer);
  ASSERT_EQ(skin.rows(), J);
  ASSERT_EQ(skin.cols(), 2 * 5);
  const M direct = inner.forward(points, joints, 2, nn::Mode::kInfer);
  for (Index c = 0; c < skin.cols(); ++c) {
    EXPECT_NEAR(skin.col(c).sum(), 1.0, 1e-12);
    const Index b = c / 5;
    for (Index j = 0; j < J; ++j) {
      // The mirror image's weight of joint mirror(j) at the same point: x·x products of the
      // mirrored joint mirror(j) (x negated) and the mirrored point (x negated).
      const Index m = rig::kMirrorJoint[static_cast<std::size_t>(j)];
      double total = 0;
      for (Index k = 0; k < J; ++k) {
        const Index km = rig::kMirrorJoint[static_cast<std::size_t>(k)];
        total += std::exp(joints(0, b * J + km) * points(0, c) + 0.1 * k);
      }
      const double mirrored = std::exp(joints(0, b * J + j) * points(0, c) + 0.1 * m) / total;
      EXPECT_NEAR(skin(j, c), 0.5 * (direct(j, c) + mirrored), 1e-12) << "point " << c << " joint " << j;
    }
  }
}

}  // namespace
}  // namespace autorig::predict
