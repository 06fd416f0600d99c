// rigctl evaluate --character on the KayKit mannequin (no neck, upper chest or shoulders):
// scored on its found joints with untrained tiny networks; a VALID avatar has no missing joint.
#include "client/evaluate_files.h"

#include "core/models/model.h"
#include "core/nn/checkpoint.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
const std::string kData = AUTORIG_SHARED_DATA_DIR;

template <class Model>
std::string save_untrained(const Model& model, const models::ModelConfig& config, const fs::path& path) {
  nn::CheckpointData data;
  data.model_config = config;
  nn::capture_model(model.params(), data);
  EXPECT_TRUE(nn::save_checkpoint(path.string(), data).ok());
  return path.string();
}

class EvaluateFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path dir = fs::path(::testing::TempDir()) / "evaluate_files_test";
    fs::create_directories(dir);
    const train::TrainConfig c = autorig::testing::tiny_config();
    options_.skeleton_path = save_untrained(*models::make_skeleton_model<float>(c.model), c.model, dir / "skel.ckpt");
    options_.skin_path = save_untrained(*models::make_skin_model<float>(c.skin_model), c.skin_model, dir / "skin.ckpt");
    options_.threads = 2;
  }
  EvaluateFilesOptions options_;
};

TEST_F(EvaluateFilesTest, ScoresKayKitOnItsFoundJoints) {
  options_.files = {kData + "/kaykit-manny/manny_med_mod.gltf", kData + "/valid/AIAN_F_1_Busi.glb"};
  const nlohmann::json rest = evaluate_files(options_);
  ASSERT_EQ(rest["characters"].size(), 2u);
  const auto& kaykit = rest["characters"][0];
  const auto missing = kaykit["missing_joints"].get<std::vector<std::string>>();
  EXPECT_NE(std::find(missing.begin(), missing.end(), "neck"), missing.end()) << kaykit.dump();
  EXPECT_TRUE(rest["characters"][1]["missing_joints"].empty());
  for (const auto& c : rest["characters"])
    for (const char* key : {"j2j", "skin_l1", "vertex_loss"}) {
      const double v = c[key].get<double>();
      EXPECT_TRUE(std::isfinite(v) && v > 0) << key << " " << c.dump();
    }
  // Re-posing by its own rig changes the body the networks see, so the scores change.
  options_.repose_deg = 30;
  const nlohmann::json posed = evaluate_files(options_);
  EXPECT_NE(posed["characters"][0]["vertex_loss"].get<double>(), kaykit["vertex_loss"].get<double>());
}

TEST_F(EvaluateFilesTest, TemplateFloorStretchesTheMeanOverTheFile) {
  options_.files = {kData + "/kaykit-manny/manny_med_mod.gltf"};
  rig::JointMatrix mean = rig::JointMatrix::Zero();
  mean.row(1).setLinSpaced(-0.9f, 0.9f);  // a column of joints up the middle of the cube
  options_.template_joints = mean;
  const nlohmann::json out = evaluate_files(options_);
  EXPECT_EQ(out["models"], "template");
  const double j2j = out["characters"][0]["j2j"].get<double>();
  EXPECT_TRUE(std::isfinite(j2j) && j2j > 0.01) << out.dump();  // a line is not the mannequin's rig
}

TEST_F(EvaluateFilesTest, RefusesWhatItCannotScore) {
  options_.files = {kData + "/kaykit-manny/absent.glb"};
  EXPECT_THROW(evaluate_files(options_), std::invalid_argument);
  options_.files = {kData + "/kaykit-manny/manny_med_mod.gltf"};
  options_.skin_path.clear();
  EXPECT_THROW(evaluate_files(options_), std::invalid_argument);
}

}  // namespace
}  // namespace autorig::client
