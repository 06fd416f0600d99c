// The pair rig-server serves by default (models/) against the template floor — the mean
// training skeleton with every point bound to its nearest bone — on real validation
// avatars, at rest and re-posed 30°: it beats the floor on every metric, j2j at rest too,
// where the avatars' shared template makes the mean skeleton hard to beat (one cloud does
// not: the served test-time resampling is what gets there, docs/model-card.md).  A model
// that regresses to the average body fails re-posed (data: about 20 s).
#include "client/evaluate_command.h"

#include "core/models/model.h"
#include "core/predict/rigger.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
const fs::path kRepo = fs::path(AUTORIG_FIXTURE_DIR).parent_path().parent_path();
const std::string kData = AUTORIG_SHARED_DATA_DIR;

// The shipped training config (its split), on the first 60 files: about 10 validation
// avatars, and a template from the training avatars among those files.
std::string write_config() {
  std::ifstream in(kRepo / "experiments/shipped-skeleton.json");
  nlohmann::json j = nlohmann::json::parse(in);
  j["data"]["paths"] = {kData + "/valid"};
  j["data"]["max_files"] = 60;
  j["data"]["synthetic_train"] = 0;
  j["data"]["synthetic_validation"] = 0;
  j["data"]["synthetic_ratio"] = 0;
  j.erase("init_checkpoint");
  const fs::path path = fs::path(::testing::TempDir()) / "shipped_models_test.json";
  std::ofstream(path) << j.dump();
  return path.string();
}

std::string served_checkpoint(const char* name) { return (kRepo / "models" / (std::string(name) + ".ckpt")).string(); }

TEST(ShippedModels, BeatTheTemplateFloorAtRestAndReposed) {
  const std::string config = write_config();
  for (const double repose : {0.0, 30.0}) {
    EvaluateOptions floor;
    floor.config_path = config;
    floor.use_template = true;
    floor.repose_deg = repose;
    floor.threads = 2;
    // Scored as served: predict::RiggerOptions' skin pruning, clouds and mirror average.
    const predict::RiggerOptions served;
    EvaluateOptions shipped{.config_path = config,
                            .skeleton_path = served_checkpoint(models::kServedSkeletonModel),
                            .skin_path = served_checkpoint(models::kServedSkinModel),
                            .repose_deg = repose,
                            .threads = 2,
                            .mirror_average = served.mirror_average,
                            .max_influences = served.transfer.max_influences,
                            .min_weight = served.transfer.min_weight,
                            .clouds = served.clouds,
                            .centre_joints = served.section_centring.joints,
                            .per_joint = false};
    const nlohmann::json floor_result = evaluate(floor);
    ASSERT_GE(floor_result["characters"].get<int>(), 5);
    const nlohmann::json f = floor_result["metrics"], m = evaluate(shipped)["metrics"];
    for (const char* key : {"j2j", "skin_l1", "vertex_loss"}) {
      EXPECT_LT(m[key].get<double>(), f[key].get<double>())
          << key << " re-posed " << repose << " deg: shipped " << m.dump() << " floor " << f.dump();
    }
  }
}

}  // namespace
}  // namespace autorig::client
