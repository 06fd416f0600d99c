// rigctl evaluate (template floor and checkpoints, at rest and re-posed) and export-model
// (float16 shipping checkpoints), on tiny synthetic-only configurations.
#include "client/evaluate_command.h"
#include "client/export_model_command.h"

#include "core/models/model.h"
#include "core/nn/checkpoint.h"
#include "core/predict/rigger.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;

class EvaluateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / "evaluate_test";
    fs::create_directories(dir_);
    train::TrainConfig config = autorig::testing::tiny_config();
    config.validation.max_vertices = 256;
    config.validation.vertex_loss_poses = 2;
    config_ = (dir_ / "train.json").string();
    std::ofstream(config_) << train::to_json(config).dump();
    // A checkpoint of the (untrained) tiny skeleton network, with optimizer state.
    skeleton_ = models::make_skeleton_model<float>(config.model);
    nn::CheckpointData data;
    data.model_config = config.model;
    nn::capture_model(skeleton_->params(), data);
    data.optimizer.name = "adam";
    data.optimizer.m.assign(static_cast<std::size_t>(skeleton_->params().size()), 0.5f);
    data.optimizer.v.assign(static_cast<std::size_t>(skeleton_->params().size()), 0.25f);
    checkpoint_ = (dir_ / "skeleton.ckpt").string();
    ASSERT_TRUE(nn::save_checkpoint(checkpoint_, data).ok());
  }
  fs::path dir_;
  std::string config_, checkpoint_;
  std::unique_ptr<models::SkeletonModel<float>> skeleton_;
};

TEST_F(EvaluateTest, TemplateFloorAtRestAndReposed) {
  EvaluateOptions o;
  o.config_path = config_;
  o.use_template = true;
  const auto rest = evaluate(o);
  o.repose_deg = 30;
  const auto posed = evaluate(o);
  EXPECT_EQ(rest["characters"].get<int>(), 2);
  for (const char* key : {"j2j", "skin_l1", "vertex_loss"}) {
    ASSERT_TRUE(rest["metrics"].contains(key)) << rest.dump();
    EXPECT_GT(rest["metrics"][key].get<double>(), 0) << key;
  }
  // The mean rest skeleton fits a re-posed body worse.
  EXPECT_GT(posed["metrics"]["j2j"].get<double>(), rest["metrics"]["j2j"].get<double>());
}

TEST_F(EvaluateTest, ScoresACheckpointAndNamesMissingInputs) {
  EvaluateOptions o;
  o.config_path = config_;
  o.skeleton_path = checkpoint_;
  const auto out = evaluate(o);
  EXPECT_GT(out["metrics"]["j2j"].get<double>(), 0);
  o.skeleton_path = (dir_ / "absent.ckpt").string();
  EXPECT_THROW(evaluate(o), std::runtime_error);
  EXPECT_THROW(evaluate(EvaluateOptions{}), std::invalid_argument);
}

TEST_F(EvaluateTest, MirrorAverageScoresTheAveragedJoints) {
  EvaluateOptions o;
  o.config_path = config_;
  o.skeleton_path = checkpoint_;
  const auto plain = evaluate(o);
  o.mirror_average = true;
  const auto averaged = evaluate(o);
  EXPECT_TRUE(averaged["mirror_average"].get<bool>());
  const double a = averaged["metrics"]["j2j"].get<double>(), p = plain["metrics"]["j2j"].get<double>();
  EXPECT_TRUE(std::isfinite(a) && a > 0);
  EXPECT_NE(a, p);  // an untrained network is far from symmetric
}

TEST_F(EvaluateTest, ExportModelWritesAHalfPrecisionModelThatLoads) {
  const std::string shipped = (dir_ / "shipped.ckpt").string();
  ASSERT_EQ(run_export_model({checkpoint_, shipped}), 0);
  auto original = nn::load_checkpoint(checkpoint_);
  auto half = nn::load_checkpoint(shipped);
  ASSERT_TRUE(original.ok() && half.ok()) << half.status();
  EXPECT_EQ(half->param_storage, nn::StorageDtype::kFloat16);
  EXPECT_TRUE(half->optimizer.m.empty());
  EXPECT_LT(fs::file_size(shipped), fs::file_size(checkpoint_) / 2);
  ASSERT_EQ(half->param_values.size(), original->param_values.size());
  for (std::size_t i = 0; i < half->param_values.size(); ++i)
    ASSERT_NEAR(half->param_values[i], original->param_values[i],
                1e-3 * std::abs(original->param_values[i]) + 1e-7) << i;
  auto rigger = predict::Rigger::from_checkpoints(shipped, "", nullptr);
  EXPECT_TRUE(rigger.ok()) << rigger.status();
  EXPECT_THROW(run_export_model({checkpoint_}), std::invalid_argument);
}

}  // namespace
}  // namespace autorig::client
