// Data parallelism over in-process thread ranks (tests/train/thread_communicator.h):
// 2 ranks × batch 8 == 1 rank × batch 16, one gradient allreduce per step, synchronized
// BatchNorm equal to BatchNorm over the whole batch.
#include "core/nn/batch_stat_reducer.h"
#include "core/nn/batchnorm.h"
#include "core/nn/checkpoint.h"
#include "core/train/trainer.h"
#include "tests/train/thread_communicator.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <mutex>

namespace autorig::train {
namespace {

namespace fs = std::filesystem;
using testing::run_ranks;
using testing::ThreadCommunicator;

class StepLosses final : public TrainObserver {
 public:
  void on_step(const StepReport& r) override { losses.push_back(r.values.at("loss")); }
  void on_epoch(const EpochReport& r) override { validation.push_back(r.validation); }
  std::vector<double> losses;
  std::vector<std::map<std::string, double>> validation;
};

struct RunOutput {
  std::vector<float> params;
  std::vector<double> losses;
  std::vector<std::map<std::string, double>> validation;
  std::int64_t float_allreduces = 0;
  std::int64_t steps = 0;
};

RunOutput train_on(int ranks, const TrainConfig& c, const std::string& name) {
  const std::string dir = (fs::temp_directory_path() / ("autorig_dp_" + name + "_" + std::to_string(::getpid()))).string();
  fs::remove_all(dir);
  RunOutput out;
  StepLosses obs;
  std::mutex mu;
  run_ranks(ranks, [&](ThreadCommunicator& comm) {
    TrainEnvironment env;
    env.comm = &comm;
    env.output_dir = dir;
    env.observer = comm.rank() == 0 ? &obs : nullptr;
    auto r = run_training(c, env);
    std::lock_guard lock(mu);
    EXPECT_TRUE(r.ok()) << r.status();
    if (comm.rank() == 0 && r.ok()) {
      out.float_allreduces = comm.float_allreduces();
      out.steps = r->steps_done;
    }
  });
  auto ck = nn::load_checkpoint(dir + "/last.ckpt");
  EXPECT_TRUE(ck.ok()) << ck.status();
  if (ck.ok()) out.params = ck->param_values;
  out.losses = obs.losses;
  out.validation = obs.validation;
  fs::remove_all(dir);
  return out;
}

TrainConfig parallel_config(BatchNormMode bn) {
  TrainConfig c = testing::tiny_config();
  c.data.synthetic_train = 16;
  c.data.synthetic_validation = 3;  // uneven over 2 ranks: the reduced metrics must still agree
  c.batch_size = 16;
  c.epochs = 2;
  c.batchnorm = bn;
  c.augment.repose_probability = 0.5;
  c.augment.mirror_probability = 0.5;
  // Adam divides every gradient element by its own magnitude, so an element whose true
  // gradient is ~0 (rounding noise) would take a full-size step in a random direction.
  // With eps = 1 (≫ |g|) the update is ≈ lr·m: parameter differences then measure gradient
  // differences, which is what the comparison is about.
  c.optim.eps = 1.0;
  c.optim.lr = 0.1;
  c.optim.lr_end = 0.1;
  return c;
}

void expect_same_run(const RunOutput& one, const RunOutput& two, double tol) {
  ASSERT_EQ(one.params.size(), two.params.size());
  ASSERT_FALSE(one.params.empty());
  double worst = 0;
  std::size_t at = 0;
  for (std::size_t i = 0; i < one.params.size(); ++i)
    if (std::abs(one.params[i] - two.params[i]) > worst) worst = std::abs(one.params[i] - two.params[i]), at = i;
  EXPECT_LT(worst, tol) << "largest parameter difference, at element " << at << " (" << one.params[at] << " vs "
                        << two.params[at] << ")";
  ASSERT_EQ(one.losses.size(), two.losses.size());
  for (std::size_t i = 0; i < one.losses.size(); ++i) EXPECT_NEAR(one.losses[i], two.losses[i], 1e-4 * (1 + one.losses[i])) << i;
  ASSERT_EQ(one.validation.size(), two.validation.size());
  for (std::size_t e = 0; e < one.validation.size(); ++e)
    for (const auto& [k, v] : one.validation[e]) EXPECT_NEAR(two.validation[e].at(k), v, 1e-4 * (1 + v)) << k;
}

// Frozen BatchNorm (running statistics, no dropout): no batch statistics, so 2 ranks × 8
// must compute what 1 rank × 16 does, up to float summation order.
TEST(DataParallel, TwoRanksOfEightEqualOneRankOfSixteen) {
  const TrainConfig c = parallel_config(BatchNormMode::kFrozen);
  const RunOutput one = train_on(1, c, "one");
  const RunOutput two = train_on(2, c, "two");
  expect_same_run(one, two, 1e-5);
  EXPECT_EQ(two.steps, 2);
  EXPECT_EQ(two.float_allreduces, two.steps);  // exactly one gradient allreduce per step
}

// Synchronized BatchNorm on 2 ranks == ordinary BatchNorm over the whole batch on 1 rank.
TEST(DataParallel, SyncBatchNormOnTwoRanksEqualsBatchNormOnOne) {
  const RunOutput one = train_on(1, parallel_config(BatchNormMode::kBatch), "bn_one");
  const RunOutput two = train_on(2, parallel_config(BatchNormMode::kSync), "bn_two");
  expect_same_run(one, two, 1e-4);
}

// Per-rank BatchNorm statistics do differ: the comparison above is not vacuous.
TEST(DataParallel, RankLocalBatchNormDiffers) {
  const RunOutput one = train_on(1, parallel_config(BatchNormMode::kBatch), "local_one");
  const RunOutput two = train_on(2, parallel_config(BatchNormMode::kBatch), "local_two");
  ASSERT_EQ(one.losses.size(), two.losses.size());
  EXPECT_GT(std::abs(one.losses[0] - two.losses[0]), 1e-6);
}

TEST(DataParallel, SyncBatchNormRejectsUnevenShards) {
  TrainConfig c = parallel_config(BatchNormMode::kSync);
  c.batch_size = 15;
  run_ranks(2, [&](ThreadCommunicator& comm) {
    TrainEnvironment env;
    env.comm = &comm;
    env.output_dir = (fs::temp_directory_path() / "autorig_dp_uneven").string();
    EXPECT_EQ(run_training(c, env).status().code(), absl::StatusCode::kInvalidArgument);
  });
}

// The BatchNorm layer itself: 2 thread ranks with 4 and 6 columns vs 10 columns at once.
class CommReducer final : public nn::BatchStatReducer {
 public:
  explicit CommReducer(Communicator& c) : c_(c) {}
  void allreduce_sum(std::span<double> v) override { c_.allreduce_sum(v); }

 private:
  Communicator& c_;
};

TEST(SyncBatchNorm, EqualsBatchNormOverTheWholeBatch) {
  const nn::Index C = 3, M = 10, split = 4;
  nn::Mat<double> x = nn::Mat<double>::Random(C, M) * 2.0;
  x.row(1).array() += 3.0;
  const nn::Mat<double> dy = nn::Mat<double>::Random(C, M);
  nn::ParamStore<double> store;
  nn::BatchNorm<double> bn(store, "bn", C);
  store.finalize(1);
  store.value(0) << 1.5, 0.5, -1.0;
  const nn::Mat<double> y = bn.forward(x, nn::Mode::kTrain);
  const nn::Mat<double> dx = bn.backward(dy);
  const std::vector<double> grads(store.grads(), store.grads() + store.size());
  const std::vector<double> running(store.buffers(), store.buffers() + store.buffer_size());

  std::vector<nn::Mat<double>> ys(2), dxs(2);
  std::vector<std::vector<double>> rank_grads(2), rank_running(2);
  run_ranks(2, [&](ThreadCommunicator& comm) {
    const int r = comm.rank();
    const nn::Index lo = r == 0 ? 0 : split, n = r == 0 ? split : M - split;
    CommReducer reducer(comm);
    nn::ParamStore<double> s;
    nn::BatchNorm<double> b(s, "bn", C);
    s.finalize(1);
    s.value(0) << 1.5, 0.5, -1.0;
    s.set_batch_stat_reducer(&reducer);
    const nn::Mat<double> xr = x.middleCols(lo, n);
    ys[static_cast<std::size_t>(r)] = b.forward(xr, nn::Mode::kTrain);
    dxs[static_cast<std::size_t>(r)] = b.backward(dy.middleCols(lo, n));
    rank_grads[static_cast<std::size_t>(r)].assign(s.grads(), s.grads() + s.size());
    rank_running[static_cast<std::size_t>(r)].assign(s.buffers(), s.buffers() + s.buffer_size());
  });
  nn::Mat<double> y2(C, M), dx2(C, M);
  y2 << ys[0], ys[1];
  dx2 << dxs[0], dxs[1];
  EXPECT_LT((y2 - y).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((dx2 - dx).cwiseAbs().maxCoeff(), 1e-12);
  for (std::size_t i = 0; i < grads.size(); ++i)  // parameter gradients: summed by the gradient allreduce
    EXPECT_NEAR(rank_grads[0][i] + rank_grads[1][i], grads[i], 1e-12);
  for (std::size_t i = 0; i < running.size(); ++i) {
    EXPECT_NEAR(rank_running[0][i], running[i], 1e-12);
    EXPECT_EQ(rank_running[0][i], rank_running[1][i]);
  }
}

}  // namespace
}  // namespace autorig::train
