#include "server/job_store.h"

#include "tests/server/test_dirs.h"

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

namespace autorig::server {
namespace {

using testing::TempDir;
namespace v1 = ::autorig::v1;

v1::JobSpec train_spec(const std::string& model = "ptcnn-skeleton", unsigned epochs = 2) {
  v1::JobSpec spec;
  spec.mutable_train()->set_model(model);
  spec.mutable_train()->set_epochs(epochs);
  return spec;
}

std::vector<std::uint64_t> sequences(const std::vector<v1::JobEvent>& events) {
  std::vector<std::uint64_t> s;
  for (const auto& e : events) s.push_back(e.sequence());
  return s;
}

class JobStoreTest : public ::testing::Test {
 protected:
  std::unique_ptr<JobStore> open() {
    auto store = JobStore::open(dir_.path() / "autorig.db", clock_, ids_);
    EXPECT_TRUE(store.ok()) << store.status();
    return std::move(*store);
  }
  TempDir dir_;
  ManualClock clock_;
  IdGenerator ids_{42};
};

TEST_F(JobStoreTest, SubmittedJobIsQueuedWithAnAcceptedEvent) {
  auto store = open();
  auto submitted = store->submit("key-1", train_spec(), 3);
  ASSERT_TRUE(submitted.ok()) << submitted.status();
  EXPECT_TRUE(submitted->created);
  EXPECT_EQ(submitted->job.state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(submitted->job.kind(), v1::JOB_KIND_TRAIN);
  EXPECT_EQ(submitted->job.max_attempts(), 3);
  EXPECT_EQ(submitted->job.attempt(), 0);
  EXPECT_EQ(submitted->job.last_sequence(), 1u);
  auto events = store->events_after(submitted->job.id(), 0, 100);
  ASSERT_TRUE(events.ok());
  ASSERT_EQ(events->size(), 1u);
  EXPECT_EQ((*events)[0].state().state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ((*events)[0].job_id(), submitted->job.id());
}

TEST_F(JobStoreTest, IdempotencyKeyReturnsTheSameJobOrAlreadyExists) {
  auto store = open();
  auto first = store->submit("same", train_spec(), 3);
  ASSERT_TRUE(first.ok());
  auto again = store->submit("same", train_spec(), 3);
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->created);
  EXPECT_EQ(again->job.id(), first->job.id());
  auto other = store->submit("same", train_spec("ptcnn-skin"), 3);
  EXPECT_EQ(other.status().code(), absl::StatusCode::kAlreadyExists);
  auto listed = store->list(v1::JOB_STATE_UNSPECIFIED, 10, "");
  ASSERT_TRUE(listed.ok());
  EXPECT_EQ(listed->jobs_size(), 1);
}

// A batch job's spec is stored with the models the server pinned; the client's retry (model
// ids empty) must find it even when the pinning would now choose other models.
TEST_F(JobStoreTest, RetryOfAPinnedBatchJobFindsIt) {
  auto store = open();
  v1::Artifact dataset;
  dataset.set_id("art-1");
  dataset.set_kind("dataset");
  dataset.set_name("meshes.zip");
  ASSERT_TRUE(store->add_artifact(dataset).ok());
  v1::JobSpec requested;
  requested.mutable_batch_predict()->set_dataset_id("art-1");
  v1::JobSpec pinned = requested;
  pinned.mutable_batch_predict()->set_skeleton_model_id("builtin:ptcnn-skeleton");
  pinned.mutable_batch_predict()->set_skin_model_id("builtin:ptcnn-skin");
  auto first = store->submit("batch", pinned, 3, &requested);
  ASSERT_TRUE(first.ok()) << first.status();
  v1::JobSpec repinned = requested;  // the serving pair changed in between
  repinned.mutable_batch_predict()->set_skeleton_model_id("builtin:pct-baseline-skeleton");
  repinned.mutable_batch_predict()->set_skin_model_id("builtin:pct-baseline-skin");
  auto retry = store->submit("batch", repinned, 3, &requested);
  ASSERT_TRUE(retry.ok()) << retry.status();
  EXPECT_FALSE(retry->created);
  EXPECT_EQ(retry->job.spec().batch_predict().skeleton_model_id(), "builtin:ptcnn-skeleton");
  // The same key naming other models explicitly is another request.
  auto other = store->submit("batch", repinned, 3, &repinned);
  EXPECT_EQ(other.status().code(), absl::StatusCode::kAlreadyExists);
}

TEST_F(JobStoreTest, ReopenAfterCloseKeepsJobsEventsAndArtifacts) {
  std::string job_id;
  {
    auto store = open();
    auto job = store->submit("k", train_spec(), 3);
    ASSERT_TRUE(job.ok());
    job_id = job->job.id();
    auto lease = store->lease_next("worker-a");
    ASSERT_TRUE(lease.ok() && lease->has_value());
    v1::ReportJobEventsRequest report;
    report.set_lease_id((*lease)->lease_id);
    report.add_events()->set_log("hello");
    report.mutable_progress()->set_step(7);
    ASSERT_TRUE(store->report(report).ok());
  }
  auto store = open();
  auto job = store->get(job_id);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(job->progress().step(), 7);
  auto events = store->events_after(job_id, 0, 100);
  ASSERT_TRUE(events.ok());
  EXPECT_EQ(sequences(*events), (std::vector<std::uint64_t>{1, 2, 3}));
  EXPECT_EQ((*events)[2].log(), "hello");
  auto leases = store->running_leases();
  ASSERT_TRUE(leases.ok());
  ASSERT_EQ(leases->size(), 1u);
  EXPECT_EQ((*leases)[0].job_id, job_id);
}

TEST_F(JobStoreTest, EventsHaveConsecutiveSequencesAcrossKindsAndResumeAfterASequence) {
  auto store = open();
  auto job = store->submit("k", train_spec(), 3);
  auto lease = store->lease_next("w");
  ASSERT_TRUE(lease.ok() && lease->has_value());
  for (int i = 0; i < 20; ++i) {
    v1::ReportJobEventsRequest report;
    report.set_lease_id((*lease)->lease_id);
    auto* m = report.add_events()->mutable_metrics();
    m->set_step(i);
    (*m->mutable_values())["loss"] = 1.0 / (i + 1);
    report.add_events()->set_log("step " + std::to_string(i));
    ASSERT_TRUE(store->report(report).ok());
  }
  auto all = store->events_after(job->job.id(), 0, 1000);
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all->size(), 42u);  // accepted, running, 40 reported
  for (std::size_t i = 0; i < all->size(); ++i) EXPECT_EQ((*all)[i].sequence(), i + 1);
  auto tail = store->events_after(job->job.id(), 30, 5);
  ASSERT_TRUE(tail.ok());
  EXPECT_EQ(sequences(*tail), (std::vector<std::uint64_t>{31, 32, 33, 34, 35}));
  EXPECT_EQ(store->get(job->job.id())->last_sequence(), 42u);
}

TEST_F(JobStoreTest, ReportRejectsStateEvents) {
  auto store = open();
  store->submit("k", train_spec(), 3).IgnoreError();
  auto lease = store->lease_next("w");
  v1::ReportJobEventsRequest report;
  report.set_lease_id((*lease)->lease_id);
  report.add_events()->mutable_state()->set_state(v1::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(store->report(report).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store->get((*lease)->job.id())->state(), v1::JOB_STATE_RUNNING);
}

// A child process writes and dies by SIGKILL without closing the database: what it
// committed must be there when the file is opened again.
TEST_F(JobStoreTest, CommittedJobsSurviveAKilledProcess) {
  const std::filesystem::path db = dir_.path() / "autorig.db";
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ManualClock clock;
    IdGenerator ids(7);
    auto store = JobStore::open(db, clock, ids);
    if (!store.ok()) ::_exit(3);
    for (int i = 0; i < 5; ++i)
      if (!(*store)->submit("crash-" + std::to_string(i), train_spec(), 3).ok()) ::_exit(4);
    auto lease = (*store)->lease_next("doomed");
    if (!lease.ok() || !lease->has_value()) ::_exit(5);
    ::kill(::getpid(), SIGKILL);
    ::_exit(6);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status)) << "child exit code " << WEXITSTATUS(status);
  ASSERT_EQ(WTERMSIG(status), SIGKILL);

  auto store = open();
  auto jobs = store->list(v1::JOB_STATE_UNSPECIFIED, 100, "");
  ASSERT_TRUE(jobs.ok());
  ASSERT_EQ(jobs->jobs_size(), 5);
  int running = 0;
  for (const auto& job : jobs->jobs()) {
    auto events = store->events_after(job.id(), 0, 100);
    ASSERT_TRUE(events.ok());
    if (job.state() == v1::JOB_STATE_RUNNING) {
      ++running;
      EXPECT_EQ(sequences(*events), (std::vector<std::uint64_t>{1, 2}));
    } else {
      EXPECT_EQ(job.state(), v1::JOB_STATE_QUEUED);
      EXPECT_EQ(sequences(*events), (std::vector<std::uint64_t>{1}));
    }
  }
  EXPECT_EQ(running, 1);
  // The same key after the crash still names the same job.
  auto again = store->submit("crash-3", train_spec(), 3);
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->created);
}

TEST_F(JobStoreTest, ListPagesNewestFirstAndFiltersByState) {
  auto store = open();
  std::vector<std::string> ids;
  for (int i = 0; i < 7; ++i) {
    clock_.advance(std::chrono::milliseconds(10));
    ids.push_back(store->submit("p" + std::to_string(i), train_spec(), 3)->job.id());
  }
  ASSERT_TRUE(store->cancel(ids[2], "test").ok());
  std::vector<std::string> seen;
  std::string token;
  for (int page = 0; page < 10; ++page) {
    auto response = store->list(v1::JOB_STATE_UNSPECIFIED, 3, token);
    ASSERT_TRUE(response.ok()) << response.status();
    for (const auto& job : response->jobs()) seen.push_back(job.id());
    token = response->next_page_token();
    if (token.empty()) break;
  }
  EXPECT_EQ(seen, (std::vector<std::string>{ids[6], ids[5], ids[4], ids[3], ids[2], ids[1], ids[0]}));
  auto cancelled = store->list(v1::JOB_STATE_CANCELLED, 10, "");
  ASSERT_EQ(cancelled->jobs_size(), 1);
  EXPECT_EQ(cancelled->jobs(0).id(), ids[2]);
  EXPECT_EQ(store->list(v1::JOB_STATE_UNSPECIFIED, 3, "garbage").status().code(), absl::StatusCode::kInvalidArgument);
}

// Jobs with megabyte config_json: a page ends at the byte budget, not at 1000 specs, and the
// pages still cover every job once.
TEST_F(JobStoreTest, ListPagesStopAtTheirByteBudget) {
  auto store = open();
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i) {
    clock_.advance(std::chrono::milliseconds(10));
    v1::JobSpec spec = train_spec();
    spec.mutable_train()->set_config_json("{\"note\": \"" + std::string(1 << 20, 'x') + "\"}");
    ids.push_back(store->submit("big" + std::to_string(i), spec, 3)->job.id());
  }
  std::vector<std::string> seen;
  std::string token;
  for (int page = 0; page < 10; ++page) {
    auto response = store->list(v1::JOB_STATE_UNSPECIFIED, 1000, token, 2u << 20);
    ASSERT_TRUE(response.ok()) << response.status();
    EXPECT_LE(response->jobs_size(), 2) << "1 MiB specs in a 2 MiB page";
    EXPECT_GE(response->jobs_size(), 1) << "a page always holds one job";
    for (const auto& job : response->jobs()) seen.push_back(job.id());
    token = response->next_page_token();
    if (token.empty()) break;
  }
  EXPECT_EQ(seen, (std::vector<std::string>{ids[4], ids[3], ids[2], ids[1], ids[0]}));
}

// The summary view: the same jobs without their config_json and artifacts, so the byte
// budget fits the whole list in one page.
TEST_F(JobStoreTest, ASummaryPageLeavesOutConfigsAndArtifacts) {
  auto store = open();
  for (int i = 0; i < 5; ++i) {
    clock_.advance(std::chrono::milliseconds(10));
    v1::JobSpec spec = train_spec();
    spec.mutable_train()->set_config_json("{\"note\": \"" + std::string(1 << 20, 'x') + "\"}");
    ASSERT_TRUE(store->submit("big" + std::to_string(i), spec, 3).ok());
  }
  auto full = store->list(v1::JOB_STATE_UNSPECIFIED, 1000, "", 2u << 20);
  auto summary = store->list(v1::JOB_STATE_UNSPECIFIED, 1000, "", 2u << 20, /*summary=*/true);
  ASSERT_TRUE(full.ok() && summary.ok());
  EXPECT_LE(full->jobs_size(), 2);
  ASSERT_EQ(summary->jobs_size(), 5) << "one page: the summaries weigh bytes, not megabytes";
  EXPECT_TRUE(summary->next_page_token().empty());
  for (int i = 0; i < full->jobs_size(); ++i) {
    const v1::Job& f = full->jobs(i);
    const v1::Job& s = summary->jobs(i);
    EXPECT_EQ(s.id(), f.id());
    EXPECT_EQ(s.state(), f.state());
    EXPECT_EQ(s.spec().train().model(), f.spec().train().model());
    EXPECT_FALSE(f.spec().train().config_json().empty());
    EXPECT_TRUE(s.spec().train().config_json().empty());
    EXPECT_EQ(s.artifacts_size(), 0);
  }
}

TEST_F(JobStoreTest, CancelQueuedNowRunningByFlag) {
  auto store = open();
  auto queued = store->submit("a", train_spec(), 3);
  auto cancelled = store->cancel(queued->job.id(), "by test");
  ASSERT_TRUE(cancelled.ok());
  EXPECT_EQ(cancelled->state(), v1::JOB_STATE_CANCELLED);

  auto running = store->submit("b", train_spec(), 3);
  auto lease = store->lease_next("w");
  ASSERT_TRUE(lease.ok() && lease->has_value());
  EXPECT_EQ((*lease)->job.id(), running->job.id());
  auto still_running = store->cancel(running->job.id(), "by test");
  ASSERT_TRUE(still_running.ok());
  EXPECT_EQ(still_running->state(), v1::JOB_STATE_RUNNING);
  auto info = store->lease((*lease)->lease_id);
  ASSERT_TRUE(info.ok());
  EXPECT_TRUE(info->cancel_requested);
  v1::FinishJobRequest finish;
  finish.set_lease_id((*lease)->lease_id);
  finish.set_state(v1::JOB_STATE_CANCELLED);
  auto done = store->finish(finish);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(store->cancel("job-missing", "x").status().code(), absl::StatusCode::kNotFound);
}

TEST_F(JobStoreTest, FinishRegistersTheTrainedModelAndEmitsAResult) {
  auto store = open();
  auto job = store->submit("t", train_spec(), 3);
  auto lease = store->lease_next("w");
  v1::JobArtifactHeader header;
  header.set_lease_id((*lease)->lease_id);
  header.set_kind("checkpoint");
  header.set_epoch(2);
  header.set_step(10);
  v1::Artifact artifact;
  artifact.set_id("art-1");
  artifact.set_kind("checkpoint");
  artifact.set_name("last.ckpt");
  artifact.set_bytes(3);
  artifact.set_sha256(std::string(64, 'a'));
  ASSERT_TRUE(store->add_job_artifact(header, artifact).ok());

  v1::FinishJobRequest finish;
  finish.set_lease_id((*lease)->lease_id);
  finish.set_state(v1::JOB_STATE_SUCCEEDED);
  finish.add_artifact_ids("art-1");
  finish.set_model_name("ptcnn-skeleton");
  finish.set_model_artifact_id("art-1");
  (*finish.mutable_metrics())["j2j"] = 0.05;
  auto done = store->finish(finish);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->state(), v1::JOB_STATE_SUCCEEDED);
  auto model = store->model(job->job.id() + ":ptcnn-skeleton");
  ASSERT_TRUE(model.ok() && model->has_value());
  EXPECT_EQ((*model)->artifact_id(), "art-1");
  EXPECT_EQ((*model)->kind(), "skeleton");
  EXPECT_DOUBLE_EQ((*model)->metrics().at("j2j"), 0.05);
  auto events = store->events_after(job->job.id(), 0, 100);
  ASSERT_EQ(events->size(), 5u);  // queued, running, checkpoint, result, succeeded
  EXPECT_TRUE((*events)[2].has_checkpoint());
  EXPECT_EQ((*events)[2].checkpoint().step(), 10);
  EXPECT_EQ((*events)[3].result().model_id(), job->job.id() + ":ptcnn-skeleton");
  EXPECT_EQ((*events)[4].state().state(), v1::JOB_STATE_SUCCEEDED);
  // Artifacts of other jobs or unknown ones are refused.
  auto other = store->submit("t2", train_spec(), 3);
  auto lease2 = store->lease_next("w");
  finish.set_lease_id((*lease2)->lease_id);
  EXPECT_EQ(store->finish(finish).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store->get(other->job.id())->state(), v1::JOB_STATE_RUNNING);
}

TEST_F(JobStoreTest, ServingPairPersists) {
  {
    auto store = open();
    ASSERT_TRUE(store->set_serving("a:skel", "b:skin").ok());
  }
  auto store = open();
  auto serving = store->serving();
  ASSERT_TRUE(serving.ok());
  EXPECT_EQ(serving->first, "a:skel");
  EXPECT_EQ(serving->second, "b:skin");
}

}  // namespace
}  // namespace autorig::server
