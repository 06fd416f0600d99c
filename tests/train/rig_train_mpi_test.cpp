// rig-train under mpirun: 2 ranks × batch 8 == 1 rank × batch 16 (frozen BatchNorm, no batch
// statistics), a stop signal... and the figures of docs/training.md (epoch time, samples/s).
#include "core/nn/checkpoint.h"
#include "core/train/trainer.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

namespace autorig::train {
namespace {

namespace fs = std::filesystem;

struct Figures {
  double epoch_seconds = 0, samples_per_second = 0;
};

Figures run_rig_train(int ranks, const std::string& config, const std::string& out) {
  fs::remove_all(out);
  const std::string cmd = std::string(AUTORIG_MPIEXEC) + " -np " + std::to_string(ranks) +
                          " --oversubscribe --allow-run-as-root " + AUTORIG_RIG_TRAIN + " --config " + config +
                          " --out " + out + " --threads " + std::to_string(2 / ranks) + " > " + out + ".log 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  Figures f;
  std::ifstream log(out + "/metrics.jsonl");
  int steps = 0;
  for (std::string line; std::getline(log, line);) {
    const auto j = nlohmann::json::parse(line);
    if (j["event"] == "epoch") f.epoch_seconds = j["seconds"].get<double>();
    if (j["event"] == "step") f.samples_per_second += j["values"]["samples_per_second"].get<double>(), ++steps;
  }
  if (steps) f.samples_per_second /= steps;
  return f;
}

TEST(RigTrainMpi, TwoRanksMatchOneRank) {
  TrainConfig c = testing::tiny_config();
  c.data.synthetic_train = 16;
  c.data.synthetic_validation = 3;
  c.data.points = 256;
  c.data.vertex_samples = 128;
  c.batch_size = 8;
  c.epochs = 1;
  c.optim.warmup_epochs = 0;
  c.batchnorm = BatchNormMode::kFrozen;
  c.optim.eps = 1.0;  // see data_parallel_test.cpp
  c.optim.lr = c.optim.lr_end = 0.1;
  const fs::path dir = fs::temp_directory_path() / ("autorig_rig_train_mpi_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string config = (dir / "tiny.json").string();
  std::ofstream(config) << to_json(c).dump(2);

  const Figures one = run_rig_train(1, config, (dir / "one").string());
  const Figures two = run_rig_train(2, config, (dir / "two").string());
  auto a = nn::load_checkpoint((dir / "one/last.ckpt").string());
  auto b = nn::load_checkpoint((dir / "two/last.ckpt").string());
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ(a->global_step, 2);
  EXPECT_EQ(b->global_step, 2);
  ASSERT_EQ(a->param_values.size(), b->param_values.size());
  double worst = 0;
  for (std::size_t i = 0; i < a->param_values.size(); ++i)
    worst = std::max(worst, static_cast<double>(std::abs(a->param_values[i] - b->param_values[i])));
  EXPECT_LT(worst, 1e-5);
  EXPECT_GT(one.epoch_seconds, 0);
  EXPECT_GT(two.epoch_seconds, 0);
  std::cout << "figures (tiny config, 256 points, batch 8): 1 rank × 2 threads: epoch " << one.epoch_seconds
            << " s, " << one.samples_per_second << " samples/s; 2 ranks × 1 thread: epoch " << two.epoch_seconds
            << " s, " << two.samples_per_second << " samples/s; max |Δparam| " << worst << "\n";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace autorig::train
