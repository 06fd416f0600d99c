#include "server/job_spec.h"

#include "tests/server/test_dirs.h"

#include <gtest/gtest.h>

namespace autorig::server {
namespace {

namespace v1 = ::autorig::v1;

class JobSpecTest : public ::testing::Test {
 protected:
  void SetUp() override { store_ = std::move(*JobStore::open(dir_.path() / "autorig.db", clock_, ids_)); }
  absl::Status check(const v1::SubmitJobRequest& r) { return validate_submit(r, *store_); }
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
  std::unique_ptr<JobStore> store_;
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

}  // namespace
}  // namespace autorig::server
