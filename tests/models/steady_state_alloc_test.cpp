// After warm-up, an inference forward pass allocates nothing on the heap: every
// activation, scratch and search buffer is kept alive between calls, and OpenBLAS packs
// into persistent buffers — also with the work split over a 2-thread pool.
#include "core/models/model.h"
#include "core/nn/thread_pool.h"
#include "tests/malloc_counter.h"

#include <gtest/gtest.h>

namespace autorig::models {
namespace {

using M = Mat<float>;

// Half the default widths with the real point counts, so GEMMs are far above Eigen's
// stack-allocation limit and every grouping stage runs at its true size.
ModelConfig half_width(const std::string& name) {
  ModelConfig c;
  c.model = name;
  c.embed = 64;
  c.fuse = 512;
  c.hidden1 = 256;
  c.hidden2 = 128;
  c.feat = 128;
  c.mlp_hidden = 256;
  c.stem = 32;
  c.local1 = 64;
  c.local2 = 128;
  c.head_hidden = 256;
  c.skin_feat = 128;
  c.skin_hidden = 256;
  return c;
}

class SteadyState : public ::testing::TestWithParam<std::string> {};

TEST_P(SteadyState, InferenceForwardAllocatesNothing) {
  const std::string name = GetParam();
  constexpr Index kBatch = 2, kPoints = 1024;
  const M points = M::Random(3, kBatch * kPoints);
  const M joints = M::Random(3, kBatch * 22);
  nn::ThreadPool pool(2);
  long during = -1;
  if (model_kind(name) == ModelKind::kSkin) {
    auto model = make_skin_model<float>(half_width(name));
    model->params().set_pool(&pool);
    for (int i = 0; i < 2; ++i) model->forward(points, joints, kBatch, Mode::kInfer);
    const long before = testing::allocations();
    model->forward(points, joints, kBatch, Mode::kInfer);
    during = testing::allocations() - before;
  } else {
    auto model = make_skeleton_model<float>(half_width(name));
    model->params().set_pool(&pool);
    for (int i = 0; i < 2; ++i) model->forward(points, kBatch, Mode::kInfer);
    const long before = testing::allocations();
    model->forward(points, kBatch, Mode::kInfer);
    during = testing::allocations() - before;
  }
  EXPECT_EQ(during, 0) << name << " allocated " << during << " times in a steady-state forward";
}

INSTANTIATE_TEST_SUITE_P(AllModels, SteadyState, ::testing::ValuesIn(model_names()),
                         [](const auto& param_info) {
                           std::string s = param_info.param;
                           for (char& ch : s) if (ch == '-') ch = '_';
                           return s;
                         });

}  // namespace
}  // namespace autorig::models
