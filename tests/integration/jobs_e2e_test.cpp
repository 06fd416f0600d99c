// Jobs end to end (issue 4 §5) with the real rig-server and `mpirun -np 2 rig-worker`:
// training streams metrics and checkpoints and its model can be served; cancel; a killed
// worker rank → the job resumes from its checkpoint on a new pool; a SIGKILLed server
// restarted on its data directory loses no job and no event; a WatchJob reconnect with the
// last sequence misses nothing.
#include "tests/integration/job_events.h"
#include "tests/integration/live_service.h"

#include "client/artifact_commands.h"
#include "client/job_watch.h"
#include "core/io/sha256.h"

#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <thread>

namespace autorig::itest {
namespace {

namespace fs = std::filesystem;
namespace v1 = autorig::v1;
using std::chrono::seconds;

// Field by field (map fields have no fixed serialized order).
bool same(const v1::JobEvent& a, const v1::JobEvent& b) {
  return google::protobuf::util::MessageDifferencer::Equals(a, b);
}

// Short leases, so a dead pool's job is requeued within seconds.
LiveServiceOptions job_service(const std::string& name) {
  return LiveServiceOptions{.ranks = 2,
                            .server_flags = {"--lease-timeout-ms", "4000", "--heartbeat-interval-ms", "1000"},
                            .tokens = {},
                            .name = name};
}

class JobsE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    service_ = std::make_unique<LiveService>(job_service(
        ::testing::UnitTest::GetInstance()->current_test_info()->name()));
    service_->start();
    client_ = service_->client();
  }
  std::unique_ptr<LiveService> service_;
  std::unique_ptr<client::ServiceClient> client_;
};

TEST_F(JobsE2E, TrainingStreamsMetricsWritesACheckpointAndItsModelServes) {
  const std::string job = submit(*client_, small_training_job("train-serve", 2, 2));
  ASSERT_FALSE(job.empty());
  v1::Job end;
  const auto events = follow_to_end(*client_, job, &end);
  ASSERT_EQ(end.state(), v1::JOB_STATE_SUCCEEDED) << end.error() << "\n" << service_->logs_tail();
  EXPECT_TRUE(contiguous(events));
  EXPECT_EQ(end.last_sequence(), events.back().sequence());

  int metrics = 0, checkpoints = 0;
  std::string model_id, checkpoint_id;
  for (const auto& e : events) {
    if (e.has_metrics()) ++metrics;
    if (e.has_checkpoint()) {
      ++checkpoints;
      checkpoint_id = e.checkpoint().artifact().id();
    }
    if (e.has_result()) model_id = e.result().model_id();
  }
  EXPECT_GE(metrics, 2);
  EXPECT_GE(checkpoints, 1);
  ASSERT_FALSE(model_id.empty());
  ASSERT_FALSE(checkpoint_id.empty());

  // The checkpoint downloads and matches its sha256 (download_artifact checks it).
  const std::string path = service_->data_dir() + "/checkpoint.bin";
  const v1::Artifact a = client::download_artifact(*client_, checkpoint_id, path);
  EXPECT_EQ(fs::file_size(path), a.bytes());
  EXPECT_EQ(io::sha256_file(path).value(), a.sha256());

  // Listed, then served.
  v1::ListModelsResponse models;
  {
    auto ctx = client_->context();
    ASSERT_TRUE(client_->stub().ListModels(ctx.get(), {}, &models).ok());
  }
  bool listed = false;
  for (const auto& m : models.models()) listed |= m.id() == model_id;
  EXPECT_TRUE(listed) << model_id;
  v1::SetServingModelRequest set;
  set.set_skeleton_model_id(model_id);
  v1::SetServingModelResponse serving;
  {
    auto ctx = client_->context();
    const grpc::Status st = client_->stub().SetServingModel(ctx.get(), set, &serving);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  EXPECT_EQ(serving.serving().skeleton_model_id(), model_id);
  v1::PredictRequest request;
  request.mutable_mesh()->mutable_file()->set_data(box_obj());
  request.mutable_mesh()->mutable_file()->set_format_hint("box.obj");
  v1::PredictResponse response;
  auto ctx = client_->context();
  const grpc::Status st = client_->stub().Predict(ctx.get(), request, &response);
  ASSERT_TRUE(st.ok()) << st.error_message() << "\n" << service_->logs_tail();
  EXPECT_EQ(response.model().skeleton_model_id(), model_id);
  EXPECT_EQ(response.joints_size(), 66);
}

TEST_F(JobsE2E, CancelAQueuedAndARunningJob) {
  const std::string running = submit(*client_, small_training_job("cancel-running", 1000, 50));
  const std::string queued = submit(*client_, small_training_job("cancel-queued", 1000, 50));
  // The first is running once it reports a step.
  read_events_until(*client_, running, 0, [](const v1::JobEvent& e) { return e.has_metrics(); }, seconds(180));
  v1::CancelJobRequest cancel;
  v1::Job after;
  cancel.set_job_id(queued);
  {
    auto ctx = client_->context();
    ASSERT_TRUE(client_->stub().CancelJob(ctx.get(), cancel, &after).ok());
  }
  EXPECT_EQ(after.state(), v1::JOB_STATE_CANCELLED) << "a queued job is cancelled at once";
  cancel.set_job_id(running);
  {
    auto ctx = client_->context();
    ASSERT_TRUE(client_->stub().CancelJob(ctx.get(), cancel, &after).ok());
  }
  v1::Job end;
  const auto events = follow_to_end(*client_, running, &end);
  EXPECT_EQ(end.state(), v1::JOB_STATE_CANCELLED) << end.error();
  EXPECT_TRUE(contiguous(events));
  ASSERT_FALSE(events.empty());
  EXPECT_TRUE(is_state(events.back(), v1::JOB_STATE_CANCELLED) || events.back().has_result() ||
              events.back().has_checkpoint() || events.back().has_log());
  // The pool is free again: a new small job runs to the end.
  const std::string next = submit(*client_, small_training_job("after-cancel", 1, 1));
  follow_to_end(*client_, next, &end);
  EXPECT_EQ(end.state(), v1::JOB_STATE_SUCCEEDED) << end.error();
}

TEST_F(JobsE2E, WatchReconnectWithTheLastSequenceMissesNothing) {
  const std::string job = submit(*client_, small_training_job("reconnect", 3, 3));
  // Read a few events, drop the stream, carry on from the last sequence — several times.
  std::vector<v1::JobEvent> pieced;
  for (int round = 0; round < 3; ++round) {
    const std::uint64_t after = pieced.empty() ? 0 : pieced.back().sequence();
    int taken = 0;
    auto part = read_events_until(*client_, job, after, [&](const v1::JobEvent&) { return ++taken == 2; }, seconds(180));
    pieced.insert(pieced.end(), part.begin(), part.end());
  }
  v1::Job end;
  const auto rest = follow_to_end(*client_, job, &end, pieced.back().sequence());
  pieced.insert(pieced.end(), rest.begin(), rest.end());
  ASSERT_EQ(end.state(), v1::JOB_STATE_SUCCEEDED) << end.error();
  EXPECT_TRUE(contiguous(pieced));
  // The same events as one uninterrupted watch from the start, field for field.
  const auto whole = follow_to_end(*client_, job);
  ASSERT_EQ(whole.size(), pieced.size());
  for (std::size_t i = 0; i < whole.size(); ++i)
    EXPECT_TRUE(same(whole[i], pieced[i])) << "event " << i + 1;
}

TEST_F(JobsE2E, KilledWorkerRankResumesFromItsCheckpointOnANewPool) {
  const std::string job = submit(*client_, small_training_job("kill-rank", 4, 6, 2));
  // Wait for a checkpoint, then kill rank 1 with SIGKILL.
  auto seen = read_events_until(*client_, job, 0, [](const v1::JobEvent& e) { return e.has_checkpoint(); }, seconds(240));
  ASSERT_FALSE(seen.empty());
  ASSERT_TRUE(seen.back().has_checkpoint());
  const std::int64_t checkpoint_step = seen.back().checkpoint().step();
  ASSERT_TRUE(service_->kill_worker_rank(1));
  // MPI takes the pool down; a new pool takes over the requeued job.
  for (int i = 0; i < 300 && !service_->workers_exited(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(service_->workers_exited()) << "mpirun survived the death of a rank";
  service_->stop_workers();
  service_->start_workers();

  v1::Job end;
  const auto rest = follow_to_end(*client_, job, &end, seen.back().sequence());
  ASSERT_EQ(end.state(), v1::JOB_STATE_SUCCEEDED) << end.error() << "\n" << service_->logs_tail();
  EXPECT_GE(end.attempt(), 2);
  seen.insert(seen.end(), rest.begin(), rest.end());
  EXPECT_TRUE(contiguous(seen));
  // The second attempt starts after the checkpoint, not from step 0.
  bool second_attempt = false;
  std::int64_t first_step_after = -1;
  for (const auto& e : rest) {
    if (e.has_state() && e.state().state() == v1::JOB_STATE_RUNNING && e.state().attempt() >= 2) second_attempt = true;
    if (second_attempt && e.has_metrics() && e.metrics().scope() == "step" && first_step_after < 0)
      first_step_after = e.metrics().step();
  }
  EXPECT_TRUE(second_attempt);
  EXPECT_GT(first_step_after, checkpoint_step) << "the resumed job restarted before its checkpoint";
}

TEST_F(JobsE2E, ServerKilledWithQueuedAndRunningJobsLosesNothing) {
  const std::string running = submit(*client_, small_training_job("crash-running", 3, 4, 2));
  const std::string queued = submit(*client_, small_training_job("crash-queued", 1, 2));
  auto seen = read_events_until(*client_, running, 0, [](const v1::JobEvent& e) { return e.has_checkpoint(); }, seconds(240));
  const v1::Job queued_before = get_job(*client_, queued);
  EXPECT_EQ(queued_before.state(), v1::JOB_STATE_QUEUED);
  // Everything the server said so far about the running job.
  const auto before = read_events_until(
      *client_, running, 0, [&](const v1::JobEvent& e) { return e.sequence() >= seen.back().sequence(); }, seconds(30));

  service_->kill_server();
  service_->start_server();  // same port, same data directory; the pool reconnects
  auto fresh = service_->client();

  // Both jobs are still there; the running one's events are unchanged.
  v1::ListJobsResponse list;
  {
    auto ctx = fresh->context();
    ASSERT_TRUE(fresh->stub().ListJobs(ctx.get(), {}, &list).ok());
  }
  std::map<std::string, v1::JobState> states;
  for (const auto& j : list.jobs()) states[j.id()] = j.state();
  ASSERT_TRUE(states.count(running));
  ASSERT_TRUE(states.count(queued));

  v1::Job end_running, end_queued;
  const auto all = follow_to_end(*fresh, running, &end_running);
  EXPECT_EQ(end_running.state(), v1::JOB_STATE_SUCCEEDED) << end_running.error() << "\n" << service_->logs_tail();
  EXPECT_TRUE(contiguous(all));
  ASSERT_GE(all.size(), before.size());
  for (std::size_t i = 0; i < before.size(); ++i)
    EXPECT_TRUE(same(all[i], before[i])) << "event " << i + 1 << " changed";
  const auto queued_events = follow_to_end(*fresh, queued, &end_queued);
  EXPECT_EQ(end_queued.state(), v1::JOB_STATE_SUCCEEDED) << end_queued.error();
  EXPECT_TRUE(contiguous(queued_events));
}

}  // namespace
}  // namespace autorig::itest
