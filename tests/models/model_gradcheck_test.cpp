// Whole-model gradient checks at reduced width, double precision, training and inference
// modes: every parameter tensor (a few entries each) and, for skin models, the joints.
#include "core/models/model.h"
#include "tests/gradcheck.h"

#include <gtest/gtest.h>

namespace autorig::models {
namespace {

using testing::check_gradient;
using testing::expect_gradient_ok;
using testing::random_matrix;
using M = Mat<double>;

ModelConfig reduced(const std::string& name) {
  ModelConfig c;
  c.model = name;
  c.seed = 7;
  c.embed = 8;
  c.fuse = 16;
  c.hidden1 = 12;
  c.hidden2 = 8;
  c.feat = 8;
  c.mlp_hidden = 12;
  c.dropout = 0.0;  // the probe loss must be a deterministic function of the parameters
  c.stem = 4;
  c.local1 = 8;
  c.local2 = 8;
  c.npoint1 = 12;
  c.npoint2 = 8;
  c.nsample = 4;
  c.heads = 2;
  c.head_hidden = 8;
  c.skin_feat = 8;
  c.skin_hidden = 12;
  return c;
}

constexpr Index kBatch = 2, kPoints = 20;

// Checks up to `per_tensor` entries of every parameter tensor.
void check_params(nn::ParamStore<double>& store, const std::function<double()>& loss,
                  const std::vector<double>& grads, const std::string& what) {
  testing::GradCheckOptions opt;
  opt.max_checks = 3;
  opt.rtol = 2e-5;
  for (const auto& spec : store.param_specs()) {
    expect_gradient_ok(check_gradient(loss, store.values() + spec.offset, spec.size(),
                                      grads.data() + spec.offset, opt),
                       what + " " + spec.name);
  }
}

class SkeletonModels : public ::testing::TestWithParam<std::tuple<std::string, Mode>> {};

TEST_P(SkeletonModels, GradientsMatchCentralDifferences) {
  const auto& [name, mode] = GetParam();
  auto model = make_skeleton_model<double>(reduced(name));
  const M points = random_matrix(3, kBatch * kPoints, 1);
  const M& out = model->forward(points, kBatch, mode);
  ASSERT_EQ(out.rows(), 3);
  ASSERT_EQ(out.cols(), kBatch * 22);
  const M r = random_matrix(3, kBatch * 22, 2);
  model->params().zero_grad();
  model->forward(points, kBatch, mode);
  model->backward(r);
  const std::vector<double> grads(model->params().grads(),
                                  model->params().grads() + model->params().size());
  auto loss = [&] { return (model->forward(points, kBatch, mode).array() * r.array()).sum(); };
  check_params(model->params(), loss, grads, name);
}

INSTANTIATE_TEST_SUITE_P(
    All, SkeletonModels,
    ::testing::Combine(::testing::Values("pct-baseline-skeleton", "ptcnn-skeleton",
                                         "ptcnn-noattn-skeleton", "ptcnn-vote-skeleton",
                                         "ptcnn-refine-skeleton"),
                       ::testing::Values(Mode::kTrain, Mode::kInfer)));

class SkinModels : public ::testing::TestWithParam<std::tuple<std::string, Mode>> {};

TEST_P(SkinModels, GradientsMatchCentralDifferences) {
  const auto& [name, mode] = GetParam();
  auto model = make_skin_model<double>(reduced(name));
  // ptcnn-bone-skin starts with the prior off (θ = 0); turned on, its path to the joints counts.
  if (const auto* theta = model->params().find_param("bone_prior.scale")) model->params().values()[theta->offset] = 3e-4;
  const M points = random_matrix(3, kBatch * kPoints, 3);
  M joints = random_matrix(3, kBatch * 22, 4);
  const M& out = model->forward(points, joints, kBatch, mode);
  ASSERT_EQ(out.rows(), 22);
  ASSERT_EQ(out.cols(), kBatch * kPoints);
  for (Index c = 0; c < out.cols(); ++c) EXPECT_NEAR(out.col(c).sum(), 1.0, 1e-12);
  const M r = random_matrix(22, kBatch * kPoints, 5);
  model->params().zero_grad();
  model->forward(points, joints, kBatch, mode);
  const M djoints = model->backward(r);
  const std::vector<double> grads(model->params().grads(),
                                  model->params().grads() + model->params().size());
  auto loss = [&] { return (model->forward(points, joints, kBatch, mode).array() * r.array()).sum(); };
  check_params(model->params(), loss, grads, name);
  expect_gradient_ok(check_gradient(loss, joints.data(), joints.size(), djoints.data()),
                     name + " joints");
}

INSTANTIATE_TEST_SUITE_P(All, SkinModels,
                         ::testing::Combine(::testing::Values("pct-baseline-skin", "ptcnn-skin", "ptcnn-bone-skin"),
                                            ::testing::Values(Mode::kTrain, Mode::kInfer)));

}  // namespace
}  // namespace autorig::models
