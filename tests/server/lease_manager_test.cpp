#include "server/lease_manager.h"

#include "tests/server/test_dirs.h"

#include <gtest/gtest.h>

namespace autorig::server {
namespace {

using std::chrono::milliseconds;
using testing::TempDir;
namespace v1 = ::autorig::v1;

class LeaseManagerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto store = JobStore::open(dir_.path() / "autorig.db", clock_, ids_);
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    leases_ = std::make_unique<LeaseManager>(*store_, clock_, kTimeout);
    v1::JobSpec spec;
    spec.mutable_train()->set_model("ptcnn-skeleton");
    job_id_ = store_->submit("k", spec, 3)->job.id();
  }

  LeaseGrant grant(const std::string& worker) {
    auto g = leases_->grant_next(worker);
    EXPECT_TRUE(g.ok() && g->has_value());
    return **g;
  }

  v1::HeartbeatResponse beat(const std::string& lease_id) {
    v1::HeartbeatRequest request;
    request.set_worker_id("w");
    request.add_lease_ids(lease_id);
    return leases_->heartbeat(request);
  }

  static constexpr milliseconds kTimeout{1000};
  TempDir dir_;
  ManualClock clock_;
  IdGenerator ids_{1};
  std::unique_ptr<JobStore> store_;
  std::unique_ptr<LeaseManager> leases_;
  std::string job_id_;
};

TEST_F(LeaseManagerTest, HeartbeatsKeepTheLease) {
  const LeaseGrant g = grant("w");
  EXPECT_EQ(g.job.attempt(), 1);
  for (int i = 0; i < 5; ++i) {
    clock_.advance(milliseconds(900));
    EXPECT_EQ(beat(g.lease_id).lost_lease_ids_size(), 0);
    EXPECT_TRUE(leases_->sweep().empty());
  }
  EXPECT_EQ(store_->get(job_id_)->state(), v1::JOB_STATE_RUNNING);
}

TEST_F(LeaseManagerTest, ASilentPoolLosesTheLeaseAtTheTimeoutExactly) {
  const LeaseGrant g = grant("w");
  clock_.advance(kTimeout - milliseconds(1));
  EXPECT_TRUE(leases_->sweep().empty());
  clock_.advance(milliseconds(1));
  const auto requeued = leases_->sweep();
  ASSERT_EQ(requeued.size(), 1u);
  EXPECT_EQ(requeued[0].state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(requeued[0].attempt(), 1);
  EXPECT_EQ(beat(g.lease_id).lost_lease_ids(0), g.lease_id);
}

TEST_F(LeaseManagerTest, RequeueIncrementsTheAttemptUntilMaxThenFails) {
  std::vector<std::string> leases;
  for (int attempt = 1; attempt <= 3; ++attempt) {
    const LeaseGrant g = grant("w" + std::to_string(attempt));
    EXPECT_EQ(g.job.attempt(), attempt);
    leases.push_back(g.lease_id);
    clock_.advance(kTimeout);
    const auto lost = leases_->sweep();
    ASSERT_EQ(lost.size(), 1u);
    EXPECT_EQ(lost[0].state(), attempt < 3 ? v1::JOB_STATE_QUEUED : v1::JOB_STATE_FAILED);
  }
  const v1::Job job = *store_->get(job_id_);
  EXPECT_EQ(job.state(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(job.attempt(), 3);
  EXPECT_NE(job.error().find("attempt 3 of 3"), std::string::npos) << job.error();
  auto none = leases_->grant_next("w4");
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
  // Events: queued, then (running, lost) three times; the last loss is FAILED.
  auto events = store_->events_after(job_id_, 0, 100);
  ASSERT_EQ(events->size(), 7u);
  EXPECT_EQ((*events)[6].state().state(), v1::JOB_STATE_FAILED);
}

TEST_F(LeaseManagerTest, ResumesFromTheLastCheckpointOfAnEarlierAttempt) {
  const LeaseGrant first = grant("w");
  EXPECT_TRUE(first.resume_checkpoint_artifact_id.empty());
  for (const char* id : {"art-a", "art-b"}) {
    clock_.advance(milliseconds(10));
    v1::JobArtifactHeader header;
    header.set_lease_id(first.lease_id);
    v1::Artifact artifact;
    artifact.set_id(id);
    artifact.set_kind("checkpoint");
    artifact.set_name(std::string(id) + ".ckpt");
    ASSERT_TRUE(store_->add_job_artifact(header, artifact).ok());
  }
  clock_.advance(kTimeout);
  leases_->sweep();
  const LeaseGrant second = grant("w2");
  EXPECT_EQ(second.job.attempt(), 2);
  EXPECT_EQ(second.resume_checkpoint_artifact_id, "art-b");
}

TEST_F(LeaseManagerTest, AStaleLeaseIsAbortedAndChangesNothing) {
  const LeaseGrant old_lease = grant("old");
  clock_.advance(kTimeout);
  leases_->sweep();
  const LeaseGrant current = grant("new");
  const v1::Job before = *store_->get(job_id_);

  v1::ReportJobEventsRequest report;
  report.set_lease_id(old_lease.lease_id);
  report.add_events()->set_log("from the past");
  report.mutable_progress()->set_step(99);
  EXPECT_EQ(store_->report(report).code(), absl::StatusCode::kAborted);

  v1::FinishJobRequest finish;
  finish.set_lease_id(old_lease.lease_id);
  finish.set_state(v1::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(store_->finish(finish).status().code(), absl::StatusCode::kAborted);

  v1::JobArtifactHeader header;
  header.set_lease_id(old_lease.lease_id);
  v1::Artifact artifact;
  artifact.set_id("art-stale");
  artifact.set_kind("checkpoint");
  EXPECT_EQ(store_->add_job_artifact(header, artifact).status().code(), absl::StatusCode::kAborted);
  EXPECT_EQ(store_->artifact("art-stale").status().code(), absl::StatusCode::kNotFound);

  const v1::Job after = *store_->get(job_id_);
  EXPECT_EQ(after.state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(after.last_sequence(), before.last_sequence());
  EXPECT_EQ(after.progress().step(), before.progress().step());
  EXPECT_EQ(beat(old_lease.lease_id).lost_lease_ids_size(), 1);
  EXPECT_EQ(beat(current.lease_id).lost_lease_ids_size(), 0);
}

TEST_F(LeaseManagerTest, CancelIsDeliveredByHeartbeatAndALostCancelledLeaseEndsCancelled) {
  const LeaseGrant g = grant("w");
  ASSERT_TRUE(store_->cancel(job_id_, "test").ok());
  const auto response = beat(g.lease_id);
  ASSERT_EQ(response.cancel_lease_ids_size(), 1);
  EXPECT_EQ(response.cancel_lease_ids(0), g.lease_id);
  clock_.advance(kTimeout);
  const auto lost = leases_->sweep();
  ASSERT_EQ(lost.size(), 1u);
  EXPECT_EQ(lost[0].state(), v1::JOB_STATE_CANCELLED);
}

// A job that keeps its pool beating but never ends is cancelled at max_job_runtime_ms.
TEST_F(LeaseManagerTest, ALeaseHeldPastTheRuntimeLimitIsCancelled) {
  leases_ = std::make_unique<LeaseManager>(*store_, clock_, kTimeout, milliseconds(3000));
  const LeaseGrant g = grant("w");
  for (int i = 0; i < 3; ++i) {
    clock_.advance(milliseconds(900));
    EXPECT_EQ(beat(g.lease_id).cancel_lease_ids_size(), 0) << "within the limit, beat " << i;
  }
  clock_.advance(milliseconds(900));  // 3.6 s held
  const v1::HeartbeatResponse over = beat(g.lease_id);
  ASSERT_EQ(over.cancel_lease_ids_size(), 1);
  EXPECT_EQ(over.cancel_lease_ids(0), g.lease_id);
  EXPECT_EQ(store_->get(job_id_)->state(), v1::JOB_STATE_RUNNING) << "the pool checkpoints and finishes it";
  EXPECT_EQ(beat(g.lease_id).cancel_lease_ids_size(), 1) << "and is told again until it does";
}

TEST_F(LeaseManagerTest, RecoverGivesRunningLeasesAFreshTimeoutAfterARestart) {
  const LeaseGrant g = grant("w");
  clock_.advance(milliseconds(900));
  // "Restart": a new manager over the same store knows nothing until recover().
  leases_ = std::make_unique<LeaseManager>(*store_, clock_, kTimeout);
  ASSERT_TRUE(leases_->recover().ok());
  clock_.advance(milliseconds(900));
  EXPECT_TRUE(leases_->sweep().empty());  // 1800 ms after the grant, 900 after the restart
  clock_.advance(milliseconds(100));
  ASSERT_EQ(leases_->sweep().size(), 1u);
  EXPECT_EQ(store_->get(job_id_)->state(), v1::JOB_STATE_QUEUED);
}

}  // namespace
}  // namespace autorig::server
