// The trainer on the real avatars (../shared/data): the identity split over all 195 VALID
// files, the KayKit mannequin skipped for its missing joints, a few training steps.
#include "core/train/dataset.h"
#include "core/train/trainer.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>

namespace autorig::train {
namespace {

namespace fs = std::filesystem;
const std::string kData = AUTORIG_SHARED_DATA_DIR;

TEST(TrainData, ValidSplitByIdentity) {
  DataConfig c;
  c.paths = {kData + "/valid"};
  c.validation_fraction = 0.2;
  c.split_seed = 1;
  nn::ThreadPool pool(2);
  auto d = load_dataset(c, &pool);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->train.size() + d->validation.size(), 195u);
  EXPECT_TRUE(d->warnings.empty());
  std::set<std::string> train_ids, val_ids;
  for (const auto& ch : d->train) train_ids.insert(ch.identity);
  for (const auto& ch : d->validation) val_ids.insert(ch.identity);
  for (const auto& id : val_ids) EXPECT_FALSE(train_ids.contains(id)) << id;
  const double n = static_cast<double>(train_ids.size() + val_ids.size());
  EXPECT_NEAR(static_cast<double>(val_ids.size()) / n, 0.2, 0.5 / n + 1e-9);
  EXPECT_GT(val_ids.size(), 1u);
  for (const auto& ch : d->train) {
    EXPECT_NEAR(ch.vertices.cwiseAbs().maxCoeff(), 1.0f, 1e-4f) << ch.name;
    EXPECT_EQ(ch.skin.cols(), ch.vertices.cols());
  }
}

TEST(TrainData, MannequinIsSkippedWithAWarning) {
  DataConfig c;
  c.paths = {kData + "/kaykit-manny/manny_med_mod.gltf", kData + "/valid/AIAN_F_1_Busi.glb"};
  c.validation_fraction = 0;
  auto d = load_dataset(c, nullptr);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->train.size(), 1u);
  ASSERT_EQ(d->warnings.size(), 1u);
  EXPECT_NE(d->warnings[0].find("missing_joints"), std::string::npos) << d->warnings[0];
}

TEST(TrainData, TrainsAFewStepsOnAvatars) {
  TrainConfig c = testing::tiny_config();
  c.data.paths = {kData + "/valid"};
  c.data.max_files = 12;
  c.data.validation_fraction = 0.25;
  c.data.synthetic_train = 2;
  c.data.synthetic_validation = 0;
  c.data.synthetic_ratio = 0.2;
  c.data.points = 256;
  c.data.vertex_samples = 128;
  c.augment.repose_probability = 0.5;
  c.epochs = 1;
  c.optim.warmup_epochs = 0;
  c.batch_size = 4;
  const std::string dir = (fs::temp_directory_path() / ("autorig_train_valid_" + std::to_string(::getpid()))).string();
  SingleProcessCommunicator comm;
  nn::ThreadPool pool(2);
  TrainEnvironment env;
  env.comm = &comm;
  env.pool = &pool;
  env.output_dir = dir;
  auto r = run_training(c, env);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_GE(r->steps_done, 2);
  EXPECT_TRUE(fs::exists(r->best_checkpoint));
  EXPECT_GT(r->best_metrics.at("j2j"), 0);
  EXPECT_LT(r->best_metrics.at("j2j"), 1);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace autorig::train
