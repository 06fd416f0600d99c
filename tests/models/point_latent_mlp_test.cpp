// PointLatentMlp computes MlpEncoder on the concatenation [p; latent of p's sample]:
// forward in both modes, the input gradients and every parameter gradient (double).
#include "core/models/blocks.h"
#include "core/models/point_latent_mlp.h"

#include <gtest/gtest.h>

#include <vector>

namespace autorig::models {
namespace {

struct Pair {
  nn::ParamStore<double> plain_store, fused_store;
  MlpEncoder<double> plain;
  PointLatentMlp<double> fused;
  Pair()
      : plain(plain_store, "mlp", 3 + 6, 10, 5), fused(fused_store, "mlp", 3, 6, 10, 5) {
    plain_store.finalize(11);
    fused_store.finalize(11);
  }
};

std::vector<double> grads(nn::ParamStore<double>& s) {
  return std::vector<double>(s.grads(), s.grads() + s.size());
}

TEST(PointLatentMlp, IsMlpEncoderOnTheConcatenation) {
  const Index batch = 3, n = 7;
  const Mat<double> p = Mat<double>::Random(3, batch * n), g = Mat<double>::Random(6, batch);
  const Mat<double> dy = Mat<double>::Random(5, batch * n);
  Mat<double> concat;
  concat_broadcast<double>(p, g, n, concat);
  for (Mode mode : {Mode::kTrain, Mode::kInfer}) {
    Pair m;
    ASSERT_EQ(m.plain_store.size(), m.fused_store.size());
    if (mode == Mode::kInfer) {  // non-trivial running statistics first
      m.plain.forward(concat, Mode::kTrain);
      m.fused.forward(p, g, Mode::kTrain);
    }
    const Mat<double> want = m.plain.forward(concat, mode);
    ASSERT_TRUE(m.fused.forward(p, g, mode).isApprox(want, 1e-12));

    m.plain_store.zero_grad();
    m.fused_store.zero_grad();
    const Mat<double>& dconcat = m.plain.backward(dy);
    m.fused.backward(dy, true);
    ASSERT_TRUE(m.fused.dp().isApprox(dconcat.topRows(3), 1e-12));
    Mat<double> dg;
    sum_broadcast_grad<double>(dconcat, 3, n, dg);
    ASSERT_TRUE(m.fused.dg().isApprox(dg, 1e-12));
    const auto a = grads(m.fused_store), b = grads(m.plain_store);
    for (std::size_t i = 0; i < a.size(); ++i) ASSERT_NEAR(a[i], b[i], 1e-12 * (1 + std::abs(b[i]))) << i;
  }
}

TEST(PointLatentMlp, RejectsInconsistentShapes) {
  Pair m;
  EXPECT_THROW(m.fused.forward(Mat<double>::Zero(3, 7), Mat<double>::Zero(6, 2), Mode::kInfer),
               std::invalid_argument);
  EXPECT_THROW(m.fused.forward(Mat<double>::Zero(4, 8), Mat<double>::Zero(6, 2), Mode::kInfer),
               std::invalid_argument);
}

}  // namespace
}  // namespace autorig::models
