// Limits and authentication end to end (issue 4 §5): an oversized mesh gets a clear error,
// a full queue RESOURCE_EXHAUSTED, a missing or wrong token UNAUTHENTICATED — and the
// server keeps serving after each.  The real rig-server with small limits and a tokens file,
// and `mpirun -np 2 rig-worker`.
#include "tests/integration/live_service.h"

#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <mutex>
#include <thread>

namespace autorig::itest {
namespace {

namespace v1 = autorig::v1;
constexpr const char* kToken = "itest-token-3c1f";

class LimitsE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    service_ = new LiveService(LiveServiceOptions{
        .ranks = 2,
        .server_flags = {"--max-vertices", "2000", "--max-message-bytes", "1048576", "--chunk-bytes", "262144",
                         "--queue-depth", "2", "--max-batch-size", "1", "--batch-delay-ms", "1"},
        .tokens = {kToken},
        .name = "limits"});
    service_->start();
  }
  static void TearDownTestSuite() {
    delete service_;
    service_ = nullptr;
  }

  static v1::PredictRequest box_request(int cells) {
    v1::PredictRequest r;
    r.mutable_mesh()->mutable_file()->set_data(box_obj(cells));
    r.mutable_mesh()->mutable_file()->set_format_hint("box.obj");
    return r;
  }

  static grpc::Status predict(const v1::PredictRequest& r, const std::string& token = "") {
    auto client = service_->client(token);
    v1::PredictResponse response;
    auto ctx = client->context();
    return client->stub().Predict(ctx.get(), r, &response);
  }

  static void expect_still_serving() {
    const grpc::Status st = predict(box_request(4));
    EXPECT_TRUE(st.ok()) << client::status_code_name(st.error_code()) << ": " << st.error_message() << "\n"
                         << service_->logs_tail();
  }

  static LiveService* service_;
};

LiveService* LimitsE2E::service_ = nullptr;

TEST_F(LimitsE2E, TooManyVerticesIsAClearError) {
  const v1::PredictRequest big = box_request(30);  // 6 · 31² = 5766 vertices > 2000
  const grpc::Status st = predict(big);
  EXPECT_TRUE(st.error_code() == grpc::StatusCode::INVALID_ARGUMENT ||
              st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED)
      << client::status_code_name(st.error_code());
  EXPECT_NE(st.error_message().find("vert"), std::string::npos) << st.error_message();
  EXPECT_NE(st.error_message().find("2000"), std::string::npos) << "the limit is named: " << st.error_message();
  expect_still_serving();
}

TEST_F(LimitsE2E, AMessageAboveTheSizeLimitIsResourceExhausted) {
  v1::PredictRequest huge;
  huge.mutable_mesh()->mutable_file()->set_data(std::string(2 << 20, 'x'));
  huge.mutable_mesh()->mutable_file()->set_format_hint("obj");
  const grpc::Status st = predict(huge);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_FALSE(st.error_message().empty());
  expect_still_serving();
}

TEST_F(LimitsE2E, AFullQueueAnswersResourceExhaustedAtOnce) {
  // 24 callers at once against a queue of 2 and batches of 1.
  std::mutex mu;
  std::map<grpc::StatusCode, int> codes;
  double slowest_rejection = 0;
  std::vector<std::thread> threads;
  const v1::PredictRequest r = box_request(12);
  for (int i = 0; i < 24; ++i)
    threads.emplace_back([&] {
      const auto t0 = std::chrono::steady_clock::now();
      const grpc::Status st = predict(r);
      const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::lock_guard lock(mu);
      ++codes[st.error_code()];
      if (st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) slowest_rejection = std::max(slowest_rejection, dt);
    });
  for (auto& t : threads) t.join();
  EXPECT_GE(codes[grpc::StatusCode::RESOURCE_EXHAUSTED], 1);
  EXPECT_GE(codes[grpc::StatusCode::OK], 1);
  EXPECT_EQ(codes[grpc::StatusCode::OK] + codes[grpc::StatusCode::RESOURCE_EXHAUSTED], 24)
      << "only OK or RESOURCE_EXHAUSTED expected";
  EXPECT_LT(slowest_rejection, 5.0) << "a rejection is immediate, not after queueing";
  expect_still_serving();
}

TEST_F(LimitsE2E, StateChangingCallsWithoutAValidTokenAreUnauthenticated) {
  for (const std::string token : {"", "wrong-token"}) {
    auto client = service_->client(token);
    {
      v1::SubmitJobRequest r;
      r.set_idempotency_key("auth-test");
      r.mutable_spec()->mutable_train()->set_model("ptcnn-skeleton");
      v1::SubmitJobResponse response;
      auto ctx = client->context();
      EXPECT_EQ(client->stub().SubmitJob(ctx.get(), r, &response).error_code(), grpc::StatusCode::UNAUTHENTICATED);
    }
    {
      v1::CancelJobRequest r;
      r.set_job_id("any");
      v1::Job response;
      auto ctx = client->context();
      EXPECT_EQ(client->stub().CancelJob(ctx.get(), r, &response).error_code(), grpc::StatusCode::UNAUTHENTICATED);
    }
    {
      v1::SetServingModelRequest r;
      r.set_skeleton_model_id("builtin:ptcnn-skeleton");
      v1::SetServingModelResponse response;
      auto ctx = client->context();
      EXPECT_EQ(client->stub().SetServingModel(ctx.get(), r, &response).error_code(),
                grpc::StatusCode::UNAUTHENTICATED);
    }
    {
      v1::DownloadArtifactRequest r;
      r.set_artifact_id("any");
      auto ctx = client->context();
      auto reader = client->stub().DownloadArtifact(ctx.get(), r);
      v1::ArtifactChunk chunk;
      while (reader->Read(&chunk)) {
      }
      EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
    }
    {
      v1::UploadDatasetResponse response;
      auto ctx = client->context();
      auto writer = client->stub().UploadDataset(ctx.get(), &response);
      v1::UploadDatasetRequest header;
      header.mutable_header()->set_name("a.obj");
      header.mutable_header()->set_total_bytes(3);
      writer->Write(header);
      writer->WritesDone();
      EXPECT_EQ(writer->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
    }
  }
  // With the token: past authentication (a missing job is NOT_FOUND, not UNAUTHENTICATED).
  auto authorized = service_->client(kToken);
  v1::CancelJobRequest r;
  r.set_job_id("no-such-job");
  v1::Job response;
  auto ctx = authorized->context();
  EXPECT_EQ(authorized->stub().CancelJob(ctx.get(), r, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  // rigctl says so with exit status 6, and names the remedy.
  std::string out;
  EXPECT_EQ(run_command({rigctl_binary(), "cancel", "no-such-job", "--server", service_->address()}, &out), 6);
  EXPECT_EQ(run_command({rigctl_binary(), "cancel", "no-such-job", "--server", service_->address(), "--token", kToken},
                        &out),
            4);
  // Predict needs no token.
  expect_still_serving();
}

}  // namespace
}  // namespace autorig::itest

namespace autorig::itest {
namespace {

// mpirun killed hard (as when its supervisor is) cannot stop its ranks; they used to retry
// the server for ever, rank 1 spinning at 100 % of a core.  Now they die with it.  (CTest
// runs each test in its own process, with its own service: the others keep their pool.)
TEST_F(LimitsE2E, RanksDieWithAKilledMpirun) {
  const std::map<int, pid_t> ranks = service_->worker_rank_pids();
  ASSERT_EQ(ranks.size(), 2u) << service_->logs_tail();
  service_->kill_pool_launcher();
  std::vector<pid_t> pids;
  for (const auto& [rank, pid] : ranks) pids.push_back(pid);
  wait_until_gone(pids, std::chrono::seconds(10));
  for (const auto& [rank, pid] : ranks) EXPECT_FALSE(process_alive(pid)) << "rank " << rank << " (pid " << pid << ") outlived mpirun";
}

}  // namespace
}  // namespace autorig::itest
