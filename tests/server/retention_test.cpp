// DeleteJob / DeleteArtifact, the retention policy, orphan collection and the storage quota
// (server/retention.h) on a real store and data directory, with a manual clock.
#include "server/retention.h"

#include "tests/server/test_dirs.h"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

namespace autorig::server {
namespace {

using testing::TempDir;
namespace fs = std::filesystem;
namespace v1 = ::autorig::v1;

constexpr auto kDay = std::chrono::hours(24);

class RetentionTest : public ::testing::Test {
 protected:
  RetentionTest() {
    config_.retention_age_ms = 0;
    files_ = std::move(*ArtifactFiles::open(dir_.path()));
    store_ = std::move(*JobStore::open(dir_.path() / "autorig.db", clock_, ids_));
  }

  Retention retention() { return Retention(*store_, *files_, clock_, config_); }

  // An artifact file with its row.
  v1::Artifact stored(const std::string& id, const std::string& kind, std::size_t bytes) {
    EXPECT_TRUE(files_->write_all(id, std::string(bytes, 'x')).ok());
    v1::Artifact a;
    a.set_id(id);
    a.set_kind(kind);
    a.set_name(id + ".bin");
    a.set_bytes(bytes);
    a.set_sha256(std::string(64, 'a'));
    EXPECT_TRUE(store_->add_artifact(a).ok());
    return a;
  }

  // A training job leased, given checkpoints (files and rows), and ended in `state`;
  // `model_checkpoint`, when set, is registered as the job's model.
  std::string ended_job(const std::string& key, const std::vector<std::string>& checkpoints,
                        const std::string& model_checkpoint = "", v1::JobState state = v1::JOB_STATE_SUCCEEDED) {
    v1::JobSpec spec;
    spec.mutable_train()->set_model("ptcnn-skeleton");
    const std::string job_id = store_->submit(key, spec, 3)->job.id();
    auto lease = store_->lease_next("w");
    EXPECT_TRUE(lease.ok() && lease->has_value());
    for (const std::string& id : checkpoints) {
      EXPECT_TRUE(files_->write_all(id, std::string(100, 'c')).ok());
      v1::JobArtifactHeader header;
      header.set_lease_id((*lease)->lease_id);
      header.set_kind("checkpoint");
      v1::Artifact a;
      a.set_id(id);
      a.set_kind("checkpoint");
      a.set_name(id + ".ckpt");
      a.set_bytes(100);
      a.set_sha256(std::string(64, 'b'));
      EXPECT_TRUE(store_->add_job_artifact(header, a).ok());
    }
    v1::FinishJobRequest finish;
    finish.set_lease_id((*lease)->lease_id);
    finish.set_state(state);
    if (state == v1::JOB_STATE_FAILED) finish.set_error("it broke");
    if (!model_checkpoint.empty()) {
      finish.set_model_name("ptcnn-skeleton");
      finish.set_model_artifact_id(model_checkpoint);
    }
    EXPECT_TRUE(store_->finish(finish).ok());
    return job_id;
  }

  bool on_disk(const std::string& id) const { return fs::exists(files_->path_of(id)); }

  TempDir dir_;
  ManualClock clock_;
  IdGenerator ids_{7};
  ServerConfig config_;
  std::unique_ptr<ArtifactFiles> files_;
  std::unique_ptr<JobStore> store_;
};

TEST_F(RetentionTest, DeleteJobRemovesItsEventsRowAndArtifactsButNotAModelsCheckpoint) {
  const std::string job = ended_job("k", {"art-best", "art-last"}, "art-best");
  Retention r = retention();
  auto deletion = r.delete_job(job);
  ASSERT_TRUE(deletion.ok()) << deletion.status();
  ASSERT_EQ(deletion->deleted.size(), 1u);
  EXPECT_EQ(deletion->deleted[0].id(), "art-last");
  EXPECT_EQ(deletion->kept, std::vector<std::string>{"art-best"});
  EXPECT_EQ(deletion->bytes(), 100u);
  EXPECT_FALSE(on_disk("art-last"));
  EXPECT_TRUE(on_disk("art-best"));
  EXPECT_TRUE(store_->artifact("art-best").ok());
  EXPECT_EQ(store_->artifact("art-last").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->get(job).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(store_->events_after(job, 0, 100)->empty());
  EXPECT_TRUE(store_->model(job + ":ptcnn-skeleton")->has_value());  // the model stays usable
  // The idempotency key is free again: the same submit makes a new job.
  v1::JobSpec spec;
  spec.mutable_train()->set_model("ptcnn-skeleton");
  auto again = store_->submit("k", spec, 3);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->created);
  EXPECT_EQ(r.delete_job(job).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(RetentionTest, DeleteJobRefusesAQueuedOrRunningJob) {
  v1::JobSpec spec;
  spec.mutable_train()->set_model("ptcnn-skeleton");
  const std::string running = store_->submit("a", spec, 3)->job.id();
  ASSERT_TRUE(store_->lease_next("w")->has_value());
  const std::string queued = store_->submit("b", spec, 3)->job.id();
  Retention r = retention();
  for (const std::string& id : {running, queued}) {
    auto refused = r.delete_job(id);
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition) << id;
    EXPECT_NE(refused.status().message().find("cancel it"), std::string::npos);
    EXPECT_TRUE(store_->get(id).ok());
  }
}

TEST_F(RetentionTest, DeleteArtifactRefusesWhileAModelOrAnActiveJobHoldsIt) {
  stored("art-data", "dataset", 10);
  v1::JobSpec spec;
  spec.mutable_batch_predict()->set_dataset_id("art-data");
  const std::string reader = store_->submit("batch", spec, 3)->job.id();
  Retention r = retention();
  auto refused = r.delete_artifact("art-data");
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find(reader), std::string::npos) << refused.status();
  EXPECT_TRUE(on_disk("art-data"));
  ASSERT_TRUE(store_->cancel(reader, "test").ok());  // queued → cancelled: no longer reads it
  auto deleted = r.delete_artifact("art-data");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(deleted->bytes(), 10u);
  EXPECT_FALSE(on_disk("art-data"));
  EXPECT_EQ(r.delete_artifact("art-data").status().code(), absl::StatusCode::kNotFound);

  ended_job("t", {"art-model"}, "art-model");
  auto model_held = r.delete_artifact("art-model");
  EXPECT_EQ(model_held.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(model_held.status().message().find("model"), std::string::npos);
  EXPECT_TRUE(on_disk("art-model"));
}

// A submit validated against a dataset that retention removed before the insert.
TEST_F(RetentionTest, SubmitReadingADeletedDatasetIsNotFound) {
  v1::JobSpec spec;
  spec.mutable_batch_predict()->set_dataset_id("art-gone");
  EXPECT_EQ(store_->submit("k", spec, 3).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(RetentionTest, AgeDeletesOldEndedJobsAndLooseUploadsNothingElse) {
  config_.retention_age_ms = std::chrono::duration_cast<std::chrono::milliseconds>(30 * kDay).count();
  const std::string old_job = ended_job("old", {"art-old"}, "", v1::JOB_STATE_FAILED);
  stored("art-upload", "dataset", 10);
  stored("art-read", "dataset", 10);
  clock_.advance(31 * kDay);
  const std::string new_job = ended_job("new", {"art-new"});
  v1::JobSpec spec;
  spec.mutable_batch_predict()->set_dataset_id("art-read");
  const std::string waiting = store_->submit("waiting", spec, 3)->job.id();  // queued, reads art-read
  Retention r = retention();
  auto removed = r.sweep();
  ASSERT_TRUE(removed.ok()) << removed.status();
  EXPECT_EQ(removed->jobs, 1);
  EXPECT_EQ(removed->artifacts, 2);  // art-old with its job, the loose upload
  EXPECT_EQ(removed->bytes, 110u);
  EXPECT_EQ(store_->get(old_job).status().code(), absl::StatusCode::kNotFound);
  EXPECT_FALSE(on_disk("art-old"));
  EXPECT_FALSE(on_disk("art-upload"));
  EXPECT_TRUE(on_disk("art-read"));  // a queued job reads it
  EXPECT_TRUE(store_->get(waiting).ok());
  EXPECT_TRUE(store_->get(new_job).ok());
  EXPECT_TRUE(on_disk("art-new"));
  // Nothing more is old enough.
  EXPECT_EQ(r.sweep()->jobs + r.sweep()->artifacts, 0);
}

TEST_F(RetentionTest, BytesDeleteTheOldestFirstUntilUnderTheLimit) {
  config_.retention_bytes = 250;
  const std::string first = ended_job("1", {"art-1"});
  clock_.advance(kDay);
  ended_job("m", {"art-m"}, "art-m");  // a model's checkpoint: never taken
  clock_.advance(kDay);
  stored("art-upload", "dataset", 100);
  clock_.advance(kDay);
  const std::string last = ended_job("3", {"art-3"});
  ASSERT_EQ(*store_->stored_bytes(), 400u);
  Retention r = retention();
  auto removed = r.sweep();
  ASSERT_TRUE(removed.ok()) << removed.status();
  EXPECT_EQ(*store_->stored_bytes(), 200u);
  EXPECT_EQ(store_->get(first).status().code(), absl::StatusCode::kNotFound);
  EXPECT_FALSE(on_disk("art-1"));
  EXPECT_FALSE(on_disk("art-upload"));
  EXPECT_TRUE(on_disk("art-m"));
  EXPECT_TRUE(on_disk("art-3"));
  EXPECT_TRUE(store_->get(last).ok());
  // Under a limit only the model's checkpoint could meet, the sweep stops at what is held.
  config_.retention_bytes = 50;
  ASSERT_TRUE(r.sweep().ok());
  EXPECT_TRUE(on_disk("art-m"));
  EXPECT_EQ(*store_->stored_bytes(), 100u);
}

TEST_F(RetentionTest, OrphanFilesGoAtStartRecordedOnesStay) {
  stored("art-kept", "dataset", 10);
  ASSERT_TRUE(files_->write_all("art-orphan", std::string(33, 'o')).ok());  // a crash before its row
  auto removed = retention().collect_orphans();
  ASSERT_TRUE(removed.ok()) << removed.status();
  EXPECT_EQ(removed->artifacts, 1);
  EXPECT_EQ(removed->bytes, 33u);
  EXPECT_FALSE(on_disk("art-orphan"));
  EXPECT_TRUE(on_disk("art-kept"));
}

TEST_F(RetentionTest, QuotaCountsStoredArtifactsAndUploadsInProgress) {
  config_.max_stored_bytes = 100;
  stored("art-a", "dataset", 60);
  Retention r = retention();
  EXPECT_TRUE(r.admit_upload(40).ok());
  auto refused = r.admit_upload(41);
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(refused.message().find("max_stored_bytes"), std::string::npos);
  {
    auto writer = files_->create("art-upload", 30);  // reserves its 30 bytes until destroyed
    ASSERT_TRUE(writer.ok());
    EXPECT_EQ(r.admit_upload(20).code(), absl::StatusCode::kResourceExhausted);
  }
  EXPECT_TRUE(r.admit_upload(20).ok());
  config_.max_stored_bytes = 0;  // no quota
  EXPECT_TRUE(r.admit_upload(1ull << 50).ok());
}

}  // namespace
}  // namespace autorig::server
