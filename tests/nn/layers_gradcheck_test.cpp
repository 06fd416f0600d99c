// Central-difference gradient checks (double) for every layer of core/nn, in training and
// inference modes: parameter gradients and input gradients.
#include "core/nn/activation.h"
#include "core/nn/batchnorm.h"
#include "core/nn/conv_bn_act.h"
#include "core/nn/conv_bn_act_max.h"
#include "core/nn/dense.h"
#include "core/nn/fused_local_op.h"
#include "core/nn/grouping.h"
#include "core/nn/joint_vote.h"
#include "core/nn/local_op.h"
#include "core/nn/multihead_attention.h"
#include "core/nn/offset_attention.h"
#include "core/nn/point_transformer_last.h"
#include "core/nn/pooling.h"
#include "core/nn/thread_pool.h"
#include "core/nn/softmax.h"
#include "tests/gradcheck.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace autorig::nn {
namespace {

using testing::check_gradient;
using testing::expect_gradient_ok;
using testing::random_matrix;
using M = Mat<double>;

// Probe loss L = Σ y ⊙ R.
double probe(const M& y, const M& r) { return (y.array() * r.array()).sum(); }

// Checks d L / d params and d L / d x for a layer given by forward (returns y) and
// backward (given R, returns dx or nullptr when the input has no gradient).
template <class Fwd, class Bwd>
void check_layer(ParamStore<double>& store, M& x, Fwd forward, Bwd backward, const std::string& what,
                 testing::GradCheckOptions opt = {}) {
  const M& y0 = forward();
  const M r = random_matrix(y0.rows(), y0.cols(), 99);
  store.zero_grad();
  forward();
  const M* dx = backward(r);
  const M dx_copy = dx ? *dx : M();
  const std::vector<double> grads(store.grads(), store.grads() + store.size());
  auto loss = [&] { return probe(forward(), r); };
  if (store.size() > 0)
    expect_gradient_ok(check_gradient(loss, store.values(), store.size(), grads.data(), opt),
                       what + " params");
  if (dx) expect_gradient_ok(check_gradient(loss, x.data(), x.size(), dx_copy.data(), opt), what + " input");
}

class Modes : public ::testing::TestWithParam<Mode> {};

TEST_P(Modes, Dense) {
  for (bool bias : {false, true}) {
    ParamStore<double> store;
    Dense<double> layer(store, "fc", 5, 4, bias);
    store.finalize(1);
    M x = random_matrix(5, 7, 2);
    check_layer(store, x, [&]() -> const M& { return layer.forward(x); },
                [&](const M& r) { return &layer.backward(r); }, "dense");
  }
}

TEST_P(Modes, BatchNorm) {
  ParamStore<double> store;
  BatchNorm<double> bn(store, "bn", 4);
  store.finalize(1);
  store.buffer(0).setRandom();  // running mean
  store.buffer(1) = store.buffer(1).array().abs() + 0.5;
  store.value(0) = random_matrix(4, 1, 5);  // weight
  M x = random_matrix(4, 9, 3);
  const Mode mode = GetParam();
  check_layer(store, x, [&]() -> const M& { return bn.forward(x, mode); },
              [&](const M& r) { return &bn.backward(r); }, "batchnorm");
}

TEST_P(Modes, ConvBnActivations) {
  for (Activation act : {Activation::kNone, Activation::kReLU, Activation::kLeakyReLU}) {
    ParamStore<double> store;
    ConvBnAct<double> block(store, "conv", "bn", 3, 6, true, act);
    store.finalize(4);
    M x = random_matrix(3, 10, 5);
    const Mode mode = GetParam();
    check_layer(store, x, [&]() -> const M& { return block.forward(x, mode); },
                [&](const M& r) { return &block.backward(r); }, "conv_bn_act");
  }
}

TEST_P(Modes, ConvBnActResidual) {  // inference: the residual added in the GEMM finish
  ParamStore<double> store;
  ConvBnAct<double> block(store, "conv", "bn", 3, 6, true, Activation::kReLU);
  store.finalize(4);
  M x = random_matrix(3, 10, 5), out = M::Zero(8, 10);  // the block writes rows 2..7
  const M residual = random_matrix(6, 10, 7);
  const Mode mode = GetParam();
  check_layer(store, x,
              [&]() -> const M& {
                block.forward_residual(x, residual, mode, out.bottomRows(6));
                return out;
              },
              [&](const M& r) { return &block.backward(r.bottomRows(6)); }, "conv_bn_act_residual");
}

TEST_P(Modes, ConvBnActMax) {  // inference: the maxima taken in the GEMM finish
  ParamStore<double> store;
  ConvBnActMax<double> block(store, "conv", "bn", 3, 6, true, Activation::kLeakyReLU);
  store.finalize(4);
  M x = random_matrix(3, 12, 5);
  const Mode mode = GetParam();
  check_layer(store, x, [&]() -> const M& { return block.forward(x, 4, mode); },
              [&](const M& r) { return &block.backward(r); }, "conv_bn_act_max");
}

TEST_P(Modes, MaxPoolGroups) {
  ParamStore<double> store;
  store.finalize(0);
  MaxPoolGroups<double> pool;
  M x = random_matrix(3, 12, 6);
  check_layer(store, x, [&]() -> const M& { return pool.forward(x, 4, GetParam()); },
              [&](const M& r) { return &pool.backward(r); }, "maxpool");
}

TEST_P(Modes, DropoutWithFixedMask) {
  ParamStore<double> store;
  store.finalize(0);
  Rng rng(3);
  Dropout<double> dp(0.3, &rng);
  M x = random_matrix(4, 6, 6);
  const Mode mode = GetParam();
  // Reseed before every forward so the numerical derivative sees the same mask.
  check_layer(store, x, [&]() -> const M& { rng.reseed(3); return dp.forward(x, mode); },
              [&](const M& r) { return &dp.backward(r); }, "dropout");
}

TEST(JointVote, LogitsAndOffsets) {
  ParamStore<double> none;
  M votes = random_matrix(4 * 5, 2 * 7, 21, 2.0);  // J = 5, B = 2, S = 7
  const M xyz = random_matrix(3, 2 * 7, 22);
  JointVote<double> vote;
  check_layer(
      none, votes, [&]() -> const M& { return vote.forward(votes, xyz, 2); },
      [&](const M& r) { return &vote.backward(r); }, "joint_vote");
}

TEST(Softmax, BothAxes) {
  for (Axis axis : {Axis::kRows, Axis::kCols}) {
    M x = random_matrix(5, 4, 7, 3.0);
    M y;
    softmax_forward<double>(axis, x, y);
    const M r = random_matrix(5, 4, 8);
    M dx;
    softmax_backward<double>(axis, y, r, dx);
    auto loss = [&] { M yy; softmax_forward<double>(axis, x, yy); return probe(yy, r); };
    expect_gradient_ok(check_gradient(loss, x.data(), x.size(), dx.data()), "softmax");
  }
}

TEST_P(Modes, OffsetAttention) {
  ParamStore<double> store;
  OffsetAttention<double> sa(store, "sa", 8);
  store.finalize(11);
  M x = random_matrix(8, 2 * 6, 12);
  const M xyz = random_matrix(3, 2 * 6, 13);
  const Mode mode = GetParam();
  check_layer(store, x, [&]() -> const M& { return sa.forward(x, xyz, 2, mode); },
              [&](const M& r) { return &sa.backward(r); }, "offset_attention");
}

// 320 columns as one sample of 3 query blocks in two lanes, or as two samples of 160 with one
// lane each, on a 2-thread pool: lanes are fixed by the sizes, so the pool must not change a
// bit of the outputs or gradients (the math is checked above).
TEST_P(Modes, OffsetAttentionOnAPoolEqualsOneThread) {
  ThreadPool pool(2);
  const M x = random_matrix(8, 320, 12);
  const M xyz = random_matrix(3, 320, 13);
  const M dy = random_matrix(8, 320, 14);
  for (Index batch : {1, 2}) {
    M out[2], dx[2], grads[2];
    for (int pooled = 0; pooled < 2; ++pooled) {
      ParamStore<double> store;
      OffsetAttention<double> sa(store, "sa", 8);
      store.finalize(11);
      if (pooled) store.set_pool(&pool);
      store.zero_grad();
      out[pooled] = sa.forward(x, xyz, batch, GetParam());
      dx[pooled] = sa.backward(dy);
      grads[pooled] = MatMap<double>(store.grads(), store.size(), 1);
    }
    EXPECT_EQ(out[1], out[0]) << "batch " << batch;
    EXPECT_EQ(dx[1], dx[0]) << "batch " << batch;
    EXPECT_EQ(grads[1], grads[0]) << "batch " << batch;
    EXPECT_GT(grads[0].cwiseAbs().maxCoeff(), 0);
  }
}

// A parameter (or, with buffer, a BN running statistic) of the layer "sa".
M sa_tensor(const ParamStore<double>& store, const std::string& name, bool buffer = false) {
  const TensorSpec* t = buffer ? store.find_buffer("sa." + name) : store.find_param("sa." + name);
  if (t == nullptr) throw std::logic_error("no tensor sa." + name);
  return Eigen::Map<const M>((buffer ? store.buffers() : store.values()) + t->offset, t->rows, t->cols);
}

// x_r = v · Â written out whole, from the layer's own parameters: the reference for the
// streamed blocks.  x: C × (B·N), xyz: 3 × (B·N) → C × (B·N).
M dense_attention_output(const ParamStore<double>& store, const M& x, const M& xyz, Index batch) {
  auto param = [&](const std::string& name) { return sa_tensor(store, name); };
  const M h = x + param("xyz_proj.weight") * xyz;
  const M q = param("q_conv.weight") * h, k = param("k_conv.weight") * h;
  const M v = (param("v_conv.weight") * h).colwise() + param("v_conv.bias").col(0);
  const Index n = x.cols() / batch;
  M xr(x.rows(), x.cols());
  for (Index b = 0; b < batch; ++b) {
    M a = q.middleCols(b * n, n).transpose() * k.middleCols(b * n, n);  // N × N, row i: query i
    for (Index i = 0; i < n; ++i) {
      a.row(i) = (a.row(i).array() - a.row(i).maxCoeff()).exp();
      a.row(i) /= a.row(i).sum();
    }
    const Eigen::VectorXd s = a.colwise().sum().transpose().array() + 1e-9;
    xr.middleCols(b * n, n) = v.middleCols(b * n, n) * a * s.cwiseInverse().asDiagonal();
  }
  return xr;
}

// The layer's inference output from the dense x_r: h + ReLU(BN(trans_conv(h − x_r))) with
// the running statistics.
M dense_inference_output(const ParamStore<double>& store, const M& x, const M& xyz, Index batch) {
  const M h = x + sa_tensor(store, "xyz_proj.weight") * xyz;
  const M z = (sa_tensor(store, "trans_conv.weight") * (h - dense_attention_output(store, x, xyz, batch)))
                  .colwise() + sa_tensor(store, "trans_conv.bias").col(0);
  const Eigen::ArrayXd scale = sa_tensor(store, "after_norm.weight").col(0).array() /
                               (sa_tensor(store, "after_norm.running_var", true).col(0).array() + 1e-5).sqrt();
  const Eigen::ArrayXd shift = sa_tensor(store, "after_norm.bias").col(0).array() -
                               scale * sa_tensor(store, "after_norm.running_mean", true).col(0).array();
  const M bn = ((z.array().colwise() * scale).colwise() + shift).matrix();
  return h + bn.cwiseMax(0.0);
}

// The attention runs in blocks of 128 queries without an N × N map.  600 columns as one
// sample make 5 blocks in two lanes; as two samples of 300, two full blocks and a partial one
// each, one lane per sample (and inference then runs by sample).  Both modes must compute the
// dense formula, x_r and the layer's inference output, on one thread and on two, and the pool
// must not change a bit.
TEST(OffsetAttentionBlocks, MatchTheDenseFormula) {
  ThreadPool pool(2);
  const M x = random_matrix(8, 600, 12);
  const M xyz = random_matrix(3, 600, 13);
  for (Index batch : {1, 2}) {
    M one_thread;
    for (ThreadPool* p : {static_cast<ThreadPool*>(nullptr), &pool}) {
      ParamStore<double> store;
      OffsetAttention<double> sa(store, "sa", 8);
      store.finalize(11);
      store.set_pool(p);
      store.buffers()[0] = 0.3;  // running statistics away from the initial 0 and 1
      store.buffers()[store.buffer_size() - 1] = 2.0;
      const M expected = dense_attention_output(store, x, xyz, batch);
      const M expected_out = dense_inference_output(store, x, xyz, batch);
      ASSERT_GT(expected.cwiseAbs().maxCoeff(), 0);
      const M out = sa.forward(x, xyz, batch, Mode::kInfer);
      EXPECT_LT((out - expected_out).cwiseAbs().maxCoeff(), 1e-12)
          << (p ? "pool" : "one thread") << ", batch " << batch;
      for (Mode mode : {Mode::kTrain, Mode::kInfer}) {
        sa.forward(x, xyz, batch, mode);
        EXPECT_LT((sa.attention_output() - expected).cwiseAbs().maxCoeff(), 1e-12)
            << (p ? "pool" : "one thread") << ", batch " << batch;
      }
      if (p == nullptr) one_thread = sa.attention_output();
      else EXPECT_EQ(sa.attention_output(), one_thread) << "batch " << batch;  // bit for bit
    }
  }
}

// 140 points make a full block of queries and a partial one, for the backward pass's rebuilt
// blocks and its lanes (the 6-point check above has a single block).
TEST(OffsetAttentionBlocks, GradientsAcrossBlocks) {
  ParamStore<double> store;
  OffsetAttention<double> sa(store, "sa", 4);
  store.finalize(11);
  M x = random_matrix(4, 140, 12);
  const M xyz = random_matrix(3, 140, 13);
  check_layer(store, x, [&]() -> const M& { return sa.forward(x, xyz, 1, Mode::kTrain); },
              [&](const M& r) { return &sa.backward(r); }, "offset_attention 140 points");
}

TEST_P(Modes, SampleAndGroupThenLocalOp) {
  ParamStore<double> store;
  LocalOp<double> local(store, "local", 2 * 3, 5);
  store.finalize(3);
  // Zero BN biases with zero running means put inference exactly on ReLU's kink for
  // all-zero groups; random values keep the check away from it.
  MatMap<double>(store.values(), store.size(), 1) = random_matrix(store.size(), 1, 21, 0.5);
  SampleAndGroup<double> group(4, 3);
  const M xyz = random_matrix(3, 2 * 10, 14);
  M feats = random_matrix(3, 2 * 10, 15);
  const Mode mode = GetParam();
  check_layer(store, feats,
              [&]() -> const M& { return local.forward(group.forward(xyz, feats, 2), 3, mode); },
              [&](const M& r) { return &group.backward(local.backward(r)); }, "group+local_op");
}

TEST_P(Modes, FusedLocalOp) {
  ParamStore<double> store;
  FusedLocalOp<double> local(store, "local", 2 * 3, 5);
  store.finalize(3);
  MatMap<double>(store.values(), store.size(), 1) = random_matrix(store.size(), 1, 21, 0.5);
  SampleAndGroup<double> group(4, 3);
  const M xyz = random_matrix(3, 2 * 10, 14);
  M feats = random_matrix(3, 2 * 10, 15);
  group.sample(xyz, 2);
  const Mode mode = GetParam();
  check_layer(store, feats, [&]() -> const M& { return local.forward(feats, group, mode); },
              [&](const M& r) { return &local.backward(r); }, "fused_local_op");
}

TEST_P(Modes, FusedLocalOpEqualsGroupThenLocalOp) {
  ParamStore<double> fused_store, ref_store;
  FusedLocalOp<double> fused(fused_store, "local", 2 * 4, 6);
  LocalOp<double> ref(ref_store, "local", 2 * 4, 6);
  fused_store.finalize(8);
  ref_store.finalize(8);
  ASSERT_EQ(fused_store.size(), ref_store.size());
  MatMap<double>(fused_store.values(), fused_store.size(), 1) = random_matrix(fused_store.size(), 1, 3);
  for (const auto& spec : ref_store.param_specs()) {  // same names, so copy by name
    const TensorSpec* f = fused_store.find_param(spec.name);
    ASSERT_NE(f, nullptr) << spec.name;
    ASSERT_NE(f, nullptr) << spec.name;
    std::copy_n(fused_store.values() + f->offset, spec.size(), ref_store.values() + spec.offset);
  }
  const M xyz = random_matrix(3, 2 * 16, 4);
  const M feats = random_matrix(4, 2 * 16, 5);
  SampleAndGroup<double> g_fused(6, 4), g_ref(6, 4);
  g_fused.sample(xyz, 2);
  const Mode mode = GetParam();
  const M y_fused = fused.forward(feats, g_fused, mode);
  const M y_ref = ref.forward(g_ref.forward(xyz, feats, 2), 4, mode);
  EXPECT_LT((y_fused - y_ref).cwiseAbs().maxCoeff(), 1e-12);
  const M r = random_matrix(6, 2 * 6, 6);
  fused_store.zero_grad();
  ref_store.zero_grad();
  const M dx_fused = fused.backward(r);
  const M dx_ref = g_ref.backward(ref.backward(r));
  EXPECT_LT((dx_fused - dx_ref).cwiseAbs().maxCoeff(), 1e-12);
  for (const auto& spec : ref_store.param_specs()) {
    const TensorSpec* f = fused_store.find_param(spec.name);
    ASSERT_NE(f, nullptr) << spec.name;
    const double diff = (ConstMatMap<double>(fused_store.grads() + f->offset, spec.size(), 1) -
                         ConstMatMap<double>(ref_store.grads() + spec.offset, spec.size(), 1))
                            .cwiseAbs()
                            .maxCoeff();
    EXPECT_LT(diff, 1e-11) << spec.name;
  }
}

TEST_P(Modes, PointTransformerLast) {
  ParamStore<double> store;
  PointTransformerLast<double> pt(store, "pt_last", 8);
  store.finalize(5);
  M x = random_matrix(8, 2 * 5, 16);
  const M xyz = random_matrix(3, 2 * 5, 17);
  const Mode mode = GetParam();
  check_layer(store, x, [&]() -> const M& { return pt.forward(x, xyz, 2, mode); },
              [&](const M& r) { return &pt.backward(r); }, "point_transformer_last");
}

TEST_P(Modes, MultiheadAttention) {
  ParamStore<double> store;
  MultiheadAttention<double> mha(store, "attention", 8, 2, 0.0, nullptr);
  store.finalize(6);
  M query = random_matrix(8, 2 * 3, 18);
  M kv = random_matrix(8, 2 * 5, 19);
  const Mode mode = GetParam();
  auto fwd = [&]() -> const M& { return mha.forward(query, kv, 2, mode); };
  check_layer(store, query, fwd, [&](const M& r) { mha.backward(r); return &mha.dquery(); },
              "mha query");
  check_layer(store, kv, fwd, [&](const M& r) { mha.backward(r); return &mha.dkv(); }, "mha kv");
}

TEST(MultiheadAttention, DropoutWithFixedMask) {
  ParamStore<double> store;
  Rng rng(9);
  MultiheadAttention<double> mha(store, "attention", 8, 4, 0.25, &rng);
  store.finalize(6);
  M query = random_matrix(8, 2 * 3, 18);
  const M kv = random_matrix(8, 2 * 5, 19);
  check_layer(store, query,
              [&]() -> const M& { rng.reseed(9); return mha.forward(query, kv, 2, Mode::kTrain); },
              [&](const M& r) { mha.backward(r); return &mha.dquery(); }, "mha dropout");
}

INSTANTIATE_TEST_SUITE_P(TrainAndInfer, Modes, ::testing::Values(Mode::kTrain, Mode::kInfer));

}  // namespace
}  // namespace autorig::nn
