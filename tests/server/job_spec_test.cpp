#include "server/job_spec.h"

#include "core/models/model.h"

#include "tests/server/test_dirs.h"

#include <gtest/gtest.h>

namespace autorig::server {
namespace {

namespace v1 = ::autorig::v1;

class JobSpecTest : public ::testing::Test {
 protected:
  void SetUp() override {
    files_ = std::move(*ArtifactFiles::open(dir_.path() / "data"));
    store_ = std::move(*JobStore::open(dir_.path() / "autorig.db", clock_, ids_));
    catalog_ = std::make_unique<ModelCatalog>(*store_, *files_, ids_);
    ASSERT_TRUE(catalog_->load("").ok());
  }
  absl::Status check(const v1::SubmitJobRequest& r) { return validate_submit(r, *store_, *catalog_).status(); }
  // A batch_predict request on a stored dataset artifact.
  v1::SubmitJobRequest batch(const std::string& skeleton = "", const std::string& skin = "") {
    v1::Artifact a;
    a.set_id("art-meshes");
    a.set_kind("dataset");
    a.set_name("meshes.zip");
    if (!store_->artifact("art-meshes").ok()) {
      EXPECT_TRUE(store_->add_artifact(a).ok());
    }
    v1::SubmitJobRequest r;
    r.set_idempotency_key("b");
    r.mutable_spec()->mutable_batch_predict()->set_dataset_id("art-meshes");
    r.mutable_spec()->mutable_batch_predict()->set_skeleton_model_id(skeleton);
    r.mutable_spec()->mutable_batch_predict()->set_skin_model_id(skin);
    return r;
  }
  static v1::SubmitJobRequest train(const std::string& config_json = "") {
    v1::SubmitJobRequest r;
    r.set_idempotency_key("k");
    r.mutable_spec()->mutable_train()->set_model("ptcnn-skin");
    r.mutable_spec()->mutable_train()->set_config_json(config_json);
    return r;
  }
  testing::TempDir dir_;
  ManualClock clock_;
  IdGenerator ids_{3};
  std::unique_ptr<ArtifactFiles> files_;
  std::unique_ptr<JobStore> store_;
  std::unique_ptr<ModelCatalog> catalog_;
};

TEST_F(JobSpecTest, AcceptsAPlainTrainingSpec) { EXPECT_TRUE(check(train()).ok()); }

TEST_F(JobSpecTest, AcceptsAConfigThatLeavesTheDataToTheWorker) {
  // The worker fills data.paths with the job's dataset, so a config need not name any.
  const absl::Status leaves_data = check(train(R"({"epochs": 2, "data": {"points": 256, "vertex_samples": 128}, "model": {"fuse": 64}})"));
  EXPECT_TRUE(leaves_data.ok()) << leaves_data;
  EXPECT_EQ(check(train(R"({"data": 3})")).code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(JobSpecTest, RejectsWithTheFieldNamed) {
  auto r = train();
  r.clear_idempotency_key();
  EXPECT_NE(check(r).message().find("idempotency_key"), std::string::npos);
  r = train();
  r.mutable_spec()->mutable_train()->set_model("resnet");
  EXPECT_NE(check(r).message().find("spec.train.model"), std::string::npos);
  r = train();
  r.mutable_spec()->mutable_train()->set_dataset_id("art-missing");
  EXPECT_NE(check(r).message().find("spec.train.dataset_id"), std::string::npos);
  EXPECT_NE(check(train("[1, 2]")).message().find("config_json"), std::string::npos);
  // 100,000 nested lists under an unknown key: refused before anything recurses on them.
  const absl::Status deep =
      check(train(R"({"extras": )" + std::string(100'000, '[') + std::string(100'000, ']') + "}"));
  EXPECT_EQ(deep.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(deep.message().find("spec.train.config_json: JSON nests deeper than 32 levels"), std::string::npos)
      << deep.message();
  const absl::Status local = check(train(R"({"init_checkpoint": "/var/lib/autorig/models/theirs.ckpt"})"));
  EXPECT_EQ(local.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(local.message().find("init_checkpoint names a file on the worker"), std::string::npos) << local.message();
  const absl::Status unknown = check(train(R"({"epochz": 3})"));
  EXPECT_EQ(unknown.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.message().find("epochz"), std::string::npos) << unknown.message();
  v1::SubmitJobRequest empty;
  empty.set_idempotency_key("e");
  EXPECT_EQ(check(empty).code(), absl::StatusCode::kInvalidArgument);
  v1::SubmitJobRequest batch;
  batch.set_idempotency_key("b");
  batch.mutable_spec()->mutable_batch_predict();
  EXPECT_NE(check(batch).message().find("dataset_id is required"), std::string::npos);
}

TEST_F(JobSpecTest, ADatasetMustBeADatasetArtifact) {
  v1::Artifact a;
  a.set_id("art-ckpt");
  a.set_kind("checkpoint");
  a.set_name("x.ckpt");
  ASSERT_TRUE(store_->add_artifact(a).ok());
  a.set_id("art-data");
  a.set_kind("dataset");
  ASSERT_TRUE(store_->add_artifact(a).ok());
  auto r = train();
  r.mutable_spec()->mutable_train()->set_dataset_id("art-ckpt");
  EXPECT_NE(check(r).message().find("not a dataset"), std::string::npos);
  r.mutable_spec()->mutable_train()->set_dataset_id("art-data");
  EXPECT_TRUE(check(r).ok());
}

TEST_F(JobSpecTest, ABatchJobHasTheServingModelsPinnedWhenItNamesNone) {
  absl::StatusOr<v1::JobSpec> spec = validate_submit(batch(), *store_, *catalog_);
  ASSERT_TRUE(spec.ok()) << spec.status();
  EXPECT_EQ(spec->batch_predict().skeleton_model_id(), std::string("builtin:") + models::kServedSkeletonModel);
  EXPECT_EQ(spec->batch_predict().skin_model_id(), std::string("builtin:") + models::kServedSkinModel);
  EXPECT_EQ(spec->batch_predict().dataset_id(), "art-meshes");
  // Serving another pair changes what an empty id means, not an explicit one.
  ASSERT_TRUE(catalog_->set_serving("builtin:pct-baseline-skeleton", "").ok());
  spec = validate_submit(batch("", "builtin:pct-baseline-skin"), *store_, *catalog_);
  ASSERT_TRUE(spec.ok()) << spec.status();
  EXPECT_EQ(spec->batch_predict().skeleton_model_id(), "builtin:pct-baseline-skeleton");
  EXPECT_EQ(spec->batch_predict().skin_model_id(), "builtin:pct-baseline-skin");
}

TEST_F(JobSpecTest, ABatchJobRefusesUnknownModelsAndModelsOfTheWrongKind) {
  const absl::Status unknown = check(batch("builtin:no-such-model"));
  EXPECT_EQ(unknown.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(unknown.message().find("spec.batch_predict"), std::string::npos) << unknown.message();
  EXPECT_NE(unknown.message().find("no-such-model"), std::string::npos) << unknown.message();
  const absl::Status wrong_kind = check(batch("builtin:ptcnn-skin"));
  EXPECT_EQ(wrong_kind.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(wrong_kind.message().find("not a skeleton model"), std::string::npos) << wrong_kind.message();
  EXPECT_EQ(check(batch("", "builtin:ptcnn-skeleton")).code(), absl::StatusCode::kInvalidArgument);
  auto bad_options = batch();
  bad_options.mutable_spec()->mutable_batch_predict()->mutable_options()->set_glb_influences(5);
  EXPECT_NE(check(bad_options).message().find("glb_influences"), std::string::npos);
  auto missing = batch();
  missing.mutable_spec()->mutable_batch_predict()->set_dataset_id("art-missing");
  EXPECT_NE(check(missing).message().find("spec.batch_predict.dataset_id"), std::string::npos);
}

}  // namespace
}  // namespace autorig::server
