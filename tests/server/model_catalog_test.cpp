#include "server/model_catalog.h"

#include "core/models/model.h"
#include "tests/server/test_dirs.h"

#include <gtest/gtest.h>

#include <fstream>

namespace autorig::server {
namespace {

using testing::TempDir;
namespace v1 = ::autorig::v1;

class ModelCatalogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    files_ = std::move(*ArtifactFiles::open(dir_.path() / "data"));
    store_ = std::move(*JobStore::open(dir_.path() / "data" / "autorig.db", clock_, ids_));
    std::filesystem::create_directories(dir_.path() / "models");
    std::ofstream(dir_.path() / "models" / (std::string(models::kServedSkeletonModel) + ".ckpt"), std::ios::binary)
        << "trained weights";
  }
  TempDir dir_;
  ManualClock clock_;
  IdGenerator ids_{5};
  std::unique_ptr<ArtifactFiles> files_;
  std::unique_ptr<JobStore> store_;
};

TEST_F(ModelCatalogTest, BuiltinsReferToCheckpointFilesOnceAndServeTheDefaults) {
  ModelCatalog catalog(*store_, *files_, ids_);
  ASSERT_TRUE(catalog.load(dir_.path() / "models").ok());
  const ServingModels serving = catalog.serving();
  EXPECT_EQ(serving.skeleton_model_id, std::string("builtin:") + models::kServedSkeletonModel);
  EXPECT_EQ(serving.skin_model_id, std::string("builtin:") + models::kServedSkinModel);
  ASSERT_FALSE(serving.skeleton_artifact_id.empty());
  EXPECT_TRUE(serving.skin_artifact_id.empty());  // no checkpoint of the skin model
  auto artifact = store_->artifact(serving.skeleton_artifact_id);
  ASSERT_TRUE(artifact.ok());
  EXPECT_EQ(artifact->sha256(), io::sha256_hex("trained weights"));
  EXPECT_EQ(files_->checksum(artifact->id())->sha256, artifact->sha256());

  ModelCatalog again(*store_, *files_, ids_);  // a restart: the same artifact, no copy
  ASSERT_TRUE(again.load(dir_.path() / "models").ok());
  EXPECT_EQ(again.serving().skeleton_artifact_id, serving.skeleton_artifact_id);

  auto models = catalog.list();
  ASSERT_TRUE(models.ok());
  int serving_count = 0;
  for (const auto& m : *models) serving_count += m.serving();
  EXPECT_EQ(serving_count, 2);
  EXPECT_GE(models->size(), 5u);
}

TEST_F(ModelCatalogTest, SetServingChecksIdsAndKindsAndPersists) {
  ModelCatalog catalog(*store_, *files_, ids_);
  ASSERT_TRUE(catalog.load("").ok());
  EXPECT_EQ(catalog.set_serving("nope", "").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(catalog.set_serving("builtin:ptcnn-skin", "").status().code(), absl::StatusCode::kInvalidArgument);
  auto version = catalog.set_serving("builtin:pct-baseline-skeleton", "");
  ASSERT_TRUE(version.ok()) << version.status();
  EXPECT_EQ(version->skin_model_id(), std::string("builtin:") + models::kServedSkinModel);
  ModelCatalog restarted(*store_, *files_, ids_);
  ASSERT_TRUE(restarted.load("").ok());
  EXPECT_EQ(restarted.serving().skeleton_model_id, "builtin:pct-baseline-skeleton");
}

}  // namespace
}  // namespace autorig::server
