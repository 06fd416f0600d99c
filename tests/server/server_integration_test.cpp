// rig-server in process on 127.0.0.1:0, driven through its real gRPC API: a fake worker
// plays WorkerService (it answers predict batches with made-up joints and drives job
// leases by hand), the tests play RigService clients.  A few seconds in all.
#include "autorig/v1/rig_service.grpc.pb.h"
#include "autorig/v1/worker_service.grpc.pb.h"
#include "server/job_store.h"
#include "server/server.h"
#include "core/io/sha256.h"
#include "core/models/model.h"
#include "server/work_dispatcher.h"
#include "tests/server/self_signed.h"
#include "tests/server/test_dirs.h"

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <future>
#include <mutex>
#include <thread>

namespace autorig::server {
namespace {

namespace v1 = ::autorig::v1;
using std::chrono::milliseconds;
using testing::TempDir;

constexpr const char* kToken = "studio-token-1";
constexpr const char* kWorkerToken = "worker-token-1";

std::chrono::system_clock::time_point in(milliseconds ms) { return std::chrono::system_clock::now() + ms; }

v1::PredictRequest tetrahedron(const std::string& id = "") {
  v1::PredictRequest request;
  request.set_request_id(id);
  auto* arrays = request.mutable_mesh()->mutable_arrays();
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f}) arrays->add_vertices(v);
  for (int f : {0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3}) arrays->add_faces(f);
  return request;
}

// Answers predict batches: joint j = (j, vertex count, batch size); counts what it computed.
class FakeWorker {
 public:
  explicit FakeWorker(std::shared_ptr<grpc::Channel> channel) : stub_(v1::WorkerService::NewStub(channel)) {
    grpc::ClientContext context;
    authorize(context);
    v1::RegisterRequest request;
    request.set_hostname("fake");
    request.set_ranks(2);
    v1::RegisterResponse response;
    const grpc::Status status = stub_->Register(&context, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    worker_id_ = response.worker_id();
    max_batch_size_ = response.max_batch_size();
  }
  ~FakeWorker() { stop(); }

  static void authorize(grpc::ClientContext& context) {
    context.AddMetadata("authorization", std::string("Bearer ") + kWorkerToken);
  }

  void serve_predicts() {
    thread_ = std::thread([this] {
      while (!stop_) {
        v1::PullWorkResponse work;
        if (!pull(work, /*accept_jobs=*/false, 100)) continue;
        if (!work.has_predict()) continue;
        const v1::PredictBatch& batch = work.predict();
        {
          std::lock_guard lock(mu_);
          last_skeleton_artifact_ = batch.skeleton_artifact_id();
        }
        v1::CompletePredictRequest done;
        done.set_worker_id(worker_id_);
        done.set_batch_id(batch.batch_id());
        done.set_compute_seconds(0.001);
        for (const auto& item : batch.items()) {
          auto* result = done.add_results();
          result->set_request_id(item.request_id());
          auto* response = result->mutable_response();
          for (int j = 0; j < 22; ++j) {
            response->add_joints(static_cast<float>(j));
            response->add_joints(static_cast<float>(item.mesh().vertices_size() / 3));
            response->add_joints(static_cast<float>(batch.items_size()));
            response->add_parents(j - 1);
          }
          ++items_computed_;
        }
        batches_.fetch_add(1);
        max_seen_batch_ = std::max<int>(max_seen_batch_, batch.items_size());
        grpc::ClientContext context;
        authorize(context);
        v1::CompletePredictResponse ignored;
        EXPECT_TRUE(stub_->CompletePredict(&context, done, &ignored).ok());
      }
    });
  }

  bool pull(v1::PullWorkResponse& work, bool accept_jobs, unsigned wait_ms) {
    grpc::ClientContext context;
    authorize(context);
    context.set_deadline(in(milliseconds(wait_ms + 2000)));
    v1::PullWorkRequest request;
    request.set_worker_id(worker_id_);
    request.set_wait_ms(wait_ms);
    request.set_accept_jobs(accept_jobs);
    return stub_->PullWork(&context, request, &work).ok();
  }

  // Pulls until a lease arrives (or the time is up).
  std::optional<v1::JobLease> lease(milliseconds within = milliseconds(5000)) {
    const auto end = std::chrono::steady_clock::now() + within;
    while (std::chrono::steady_clock::now() < end) {
      v1::PullWorkResponse work;
      if (pull(work, true, 200) && work.has_lease()) return work.lease();
    }
    return std::nullopt;
  }

  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

  v1::WorkerService::Stub& stub() { return *stub_; }
  const std::string& id() const { return worker_id_; }
  int items_computed() const { return items_computed_; }
  int max_seen_batch() const { return max_seen_batch_; }
  std::string last_skeleton_artifact() const {
    std::lock_guard lock(mu_);
    return last_skeleton_artifact_;
  }
  unsigned max_batch_size() const { return max_batch_size_; }

 private:
  std::unique_ptr<v1::WorkerService::Stub> stub_;
  std::string worker_id_;
  unsigned max_batch_size_ = 0;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<int> items_computed_{0}, batches_{0}, max_seen_batch_{0};
  mutable std::mutex mu_;
  std::string last_skeleton_artifact_;
};

class ServerIntegrationTest : public ::testing::Test {
 protected:
  void SetUp() override { start(); }
  void TearDown() override {
    worker_.reset();
    if (server_) server_->shutdown();
  }

  // Metrics are off unless a test wants them: stopping the HTTP exposer costs ~2 s.
  void start(bool with_metrics = false, bool with_tls = false) {
    std::ofstream(dir_.path() / "tokens") << "# test tokens\n" << kToken << "\n";
    ServerOptions options;
    options.listen = "127.0.0.1:0";
    if (with_metrics) options.metrics_listen = "127.0.0.1:0";
    options.data_dir = dir_.path() / "data";
    options.tokens_file = (dir_.path() / "tokens").string();
    std::ofstream(dir_.path() / "worker-tokens") << kWorkerToken << "\n";
    options.worker_tokens_file = (dir_.path() / "worker-tokens").string();
    options.port_file = (dir_.path() / "port").string();
    options.config.max_batch_size = 4;
    options.config.batch_delay_ms = 20;
    options.config.queue_depth = 8;
    options.config.lease_timeout_ms = 800;
    options.config.heartbeat_interval_ms = 100;
    options.config.max_attempts = 3;
    options.config.drain_timeout_ms = 500;
    options.config.shutdown_grace_ms = 500;
    if (with_tls) {
      const auto pair = testing::make_self_signed_localhost();
      certificate_pem_ = pair.certificate_pem;
      std::ofstream(dir_.path() / "cert.pem") << pair.certificate_pem;
      std::ofstream(dir_.path() / "key.pem") << pair.private_key_pem;
      options.tls_cert_file = (dir_.path() / "cert.pem").string();
      options.tls_key_file = (dir_.path() / "key.pem").string();
    }
    auto server = RigServer::start(options);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    grpc::ChannelArguments args;
    channel_ = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(server_->port()),
                                         grpc::InsecureChannelCredentials(), args);
    rig_ = v1::RigService::NewStub(channel_);
  }

  std::shared_ptr<grpc::Channel> worker_channel() { return channel_; }

  void authorize(grpc::ClientContext& context) { context.AddMetadata("authorization", std::string("Bearer ") + kToken); }

  grpc::Status predict(const v1::PredictRequest& request, v1::PredictResponse& response,
                       milliseconds deadline = milliseconds(10000)) {
    grpc::ClientContext context;
    context.set_deadline(in(deadline));
    return rig_->Predict(&context, request, &response);
  }

  std::string submit_training(const std::string& key, v1::SubmitJobResponse* out = nullptr) {
    grpc::ClientContext context;
    authorize(context);
    v1::SubmitJobRequest request;
    request.set_idempotency_key(key);
    request.mutable_spec()->mutable_train()->set_model("ptcnn-skeleton");
    request.mutable_spec()->mutable_train()->set_epochs(2);
    v1::SubmitJobResponse response;
    const grpc::Status status = rig_->SubmitJob(&context, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    if (out != nullptr) *out = response;
    return response.job_id();
  }

  std::vector<v1::JobEvent> watch(const std::string& job_id, std::uint64_t after, grpc::Status* status_out,
                                  milliseconds deadline = milliseconds(10000)) {
    grpc::ClientContext context;
    context.set_deadline(in(deadline));
    v1::WatchJobRequest request;
    request.set_job_id(job_id);
    request.set_after_sequence(after);
    auto reader = rig_->WatchJob(&context, request);
    std::vector<v1::JobEvent> events;
    v1::JobEvent event;
    while (reader->Read(&event)) events.push_back(event);
    *status_out = reader->Finish();
    return events;
  }

  template <class Pred>
  static bool eventually(Pred pred, milliseconds within = milliseconds(5000)) {
    const auto end = std::chrono::steady_clock::now() + within;
    while (std::chrono::steady_clock::now() < end) {
      if (pred()) return true;
      std::this_thread::sleep_for(milliseconds(5));
    }
    return pred();
  }

  std::string scrape_metrics() {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(server_->metrics_port()));
    ::inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      ::close(fd);
      return {};
    }
    const std::string request = "GET /metrics HTTP/1.0\r\nHost: localhost\r\n\r\n";
    (void)::write(fd, request.data(), request.size());
    std::string body;
    char buffer[4096];
    for (ssize_t n; (n = ::read(fd, buffer, sizeof buffer)) > 0;) body.append(buffer, static_cast<std::size_t>(n));
    ::close(fd);
    return body;
  }

  TempDir dir_;
  std::string certificate_pem_;
  std::unique_ptr<RigServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::RigService::Stub> rig_;
  std::unique_ptr<FakeWorker> worker_;
};

TEST_F(ServerIntegrationTest, WritesThePortFileAndReportsHealthServing) {
  std::ifstream port_file(dir_.path() / "port");
  int port = 0;
  port_file >> port;
  EXPECT_EQ(port, server_->port());

  grpc::GenericStub generic(channel_);
  grpc::ClientContext context;
  context.set_deadline(in(milliseconds(5000)));
  grpc::ByteBuffer request, response;  // HealthCheckRequest{} serializes to nothing
  grpc::Slice empty;
  request = grpc::ByteBuffer(&empty, 1);
  std::promise<grpc::Status> done;
  generic.UnaryCall(&context, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                    [&](grpc::Status s) { done.set_value(s); });
  const grpc::Status status = done.get_future().get();
  ASSERT_TRUE(status.ok()) << status.error_message();
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));  // status: SERVING
}

TEST_F(ServerIntegrationTest, PredictRoundTripThroughAFakeWorker) {
  worker_ = std::make_unique<FakeWorker>(worker_channel());
  worker_->serve_predicts();
  v1::PredictResponse response;
  const grpc::Status status = predict(tetrahedron("req-abc"), response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.request_id(), "req-abc");
  ASSERT_EQ(response.joints_size(), 66);
  EXPECT_EQ(response.joints(1), 4.f);  // the worker saw the 4 vertices
  EXPECT_EQ(response.batch_size(), 1u);
  EXPECT_EQ(response.model().skeleton_model_id(), std::string("builtin:") + models::kServedSkeletonModel);
  EXPECT_EQ(response.model().skin_model_id(), std::string("builtin:") + models::kServedSkinModel);
  EXPECT_GT(response.timings().total_seconds(), 0.0);
  EXPECT_GE(response.timings().total_seconds(), response.timings().queue_seconds());
  EXPECT_DOUBLE_EQ(response.timings().compute_seconds(), 0.001);
  EXPECT_EQ(worker_->max_batch_size(), 4u);
}

TEST_F(ServerIntegrationTest, QueuedRequestsAreBatchedUpToTheMaximum) {
  std::vector<std::future<std::pair<grpc::Status, v1::PredictResponse>>> calls;
  for (int i = 0; i < 8; ++i)
    calls.push_back(std::async(std::launch::async, [this, i] {
      v1::PredictResponse response;
      grpc::Status status = predict(tetrahedron("b" + std::to_string(i)), response);
      return std::make_pair(status, response);
    }));
  ASSERT_TRUE(eventually([&] { return server_->dispatcher().queued() == 8; }));
  worker_ = std::make_unique<FakeWorker>(worker_channel());  // only now a worker comes
  worker_->serve_predicts();
  for (auto& call : calls) {
    auto [status, response] = call.get();
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.batch_size(), 4u);
    EXPECT_EQ(response.joints(2), 4.f);  // the worker saw a batch of 4
  }
  EXPECT_EQ(worker_->items_computed(), 8);
  EXPECT_EQ(worker_->max_seen_batch(), 4);
}

TEST_F(ServerIntegrationTest, FullQueueAnswersResourceExhaustedAtOnceAndTheServerKeepsServing) {
  std::vector<std::future<grpc::Status>> waiting;
  for (int i = 0; i < 8; ++i)
    waiting.push_back(std::async(std::launch::async, [this] {
      v1::PredictResponse response;
      return predict(tetrahedron(), response);
    }));
  ASSERT_TRUE(eventually([&] { return server_->dispatcher().queued() == 8; }));
  const auto start = std::chrono::steady_clock::now();
  v1::PredictResponse response;
  const grpc::Status full = predict(tetrahedron(), response);
  EXPECT_EQ(full.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << full.error_message();
  EXPECT_LT(std::chrono::steady_clock::now() - start, milliseconds(1000));
  worker_ = std::make_unique<FakeWorker>(worker_channel());
  worker_->serve_predicts();
  for (auto& w : waiting) EXPECT_TRUE(w.get().ok());
  EXPECT_TRUE(predict(tetrahedron(), response).ok());
}

TEST_F(ServerIntegrationTest, ARequestWhoseDeadlinePassesInTheQueueIsNotComputed) {
  v1::PredictResponse response;
  const grpc::Status late = predict(tetrahedron("late"), response, milliseconds(200));
  EXPECT_EQ(late.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  ASSERT_TRUE(eventually([&] { return server_->dispatcher().queued() == 0; }));
  worker_ = std::make_unique<FakeWorker>(worker_channel());
  worker_->serve_predicts();
  ASSERT_TRUE(predict(tetrahedron("on-time"), response).ok());
  EXPECT_EQ(worker_->items_computed(), 1);  // only "on-time"
}

TEST_F(ServerIntegrationTest, InvalidAndOversizedMeshesAreInvalidArgumentAndTheServerKeepsServing) {
  worker_ = std::make_unique<FakeWorker>(worker_channel());
  worker_->serve_predicts();
  v1::PredictResponse response;
  v1::PredictRequest bad = tetrahedron();
  bad.mutable_mesh()->mutable_arrays()->set_faces(0, 77);
  grpc::Status status = predict(bad, response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("mesh.arrays.faces"), std::string::npos) << status.error_message();

  v1::PredictRequest garbage;
  garbage.mutable_mesh()->mutable_file()->set_data("this is not a mesh");
  garbage.mutable_mesh()->mutable_file()->set_format_hint("glb");
  status = predict(garbage, response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_FALSE(status.error_message().empty());

  v1::PredictRequest huge = tetrahedron();
  huge.mutable_mesh()->mutable_arrays()->mutable_vertices()->Resize(3 * 1'000'001, 0.5f);
  status = predict(huge, response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("max_vertices"), std::string::npos) << status.error_message();

  EXPECT_TRUE(predict(tetrahedron(), response).ok());
  EXPECT_EQ(worker_->items_computed(), 1);
}

// A studio token does not authenticate a worker, and a server with studio tokens but no
// separate worker credential does not start.
TEST_F(ServerIntegrationTest, StudioTokensDoNotDriveWorkerService) {
  auto stub = v1::WorkerService::NewStub(worker_channel());
  grpc::ClientContext context;
  authorize(context);  // the studio's token
  v1::RegisterRequest request;
  request.set_hostname("intruder");
  v1::RegisterResponse response;
  EXPECT_EQ(stub->Register(&context, request, &response).error_code(), grpc::StatusCode::UNAUTHENTICATED);

  ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.data_dir = dir_.path() / "other-data";
  options.tokens_file = (dir_.path() / "tokens").string();
  auto refused = RigServer::start(options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("--tokens needs --worker-tokens"), std::string::npos) << refused.status();

  // Without tokens, only on loopback unless --allow-open says so.
  ServerOptions open;
  open.listen = "0.0.0.0:0";
  open.data_dir = dir_.path() / "open-data";
  auto exposed = RigServer::start(open);
  ASSERT_FALSE(exposed.ok());
  EXPECT_NE(exposed.status().message().find("without --tokens"), std::string::npos) << exposed.status();
  open.allow_open = true;
  auto allowed = RigServer::start(open);
  ASSERT_TRUE(allowed.ok()) << allowed.status();
  (*allowed)->shutdown();
}

TEST_F(ServerIntegrationTest, StateChangingCallsNeedAToken) {
  v1::SubmitJobRequest request;
  request.set_idempotency_key("no-token");
  request.mutable_spec()->mutable_train()->set_model("ptcnn-skeleton");
  v1::SubmitJobResponse response;
  {
    grpc::ClientContext context;
    EXPECT_EQ(rig_->SubmitJob(&context, request, &response).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer wrong");
    EXPECT_EQ(rig_->SubmitJob(&context, request, &response).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    v1::CancelJobRequest cancel;
    cancel.set_job_id("job-x");
    v1::Job job;
    EXPECT_EQ(rig_->CancelJob(&context, cancel, &job).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    v1::SetServingModelRequest set;
    v1::SetServingModelResponse ignored;
    EXPECT_EQ(rig_->SetServingModel(&context, set, &ignored).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    v1::UploadDatasetResponse uploaded;
    auto writer = rig_->UploadDataset(&context, &uploaded);
    v1::UploadDatasetRequest header;
    header.mutable_header()->set_name("x.glb");
    header.mutable_header()->set_total_bytes(1);
    writer->Write(header);
    writer->WritesDone();
    EXPECT_EQ(writer->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    v1::DownloadArtifactRequest download;
    download.set_artifact_id("art-x");
    auto reader = rig_->DownloadArtifact(&context, download);
    v1::ArtifactChunk chunk;
    EXPECT_FALSE(reader->Read(&chunk));
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  // Read-only calls are open, and the right token works.
  {
    grpc::ClientContext context;
    v1::ListModelsResponse models;
    ASSERT_TRUE(rig_->ListModels(&context, v1::ListModelsRequest(), &models).ok());
    EXPECT_GE(models.models_size(), 5);
  }
  EXPECT_FALSE(submit_training("with-token").empty());
  // The worker API takes the worker token only.
  auto worker_stub = v1::WorkerService::NewStub(channel_);
  v1::RegisterRequest reg;
  reg.set_ranks(1);
  v1::RegisterResponse registered;
  {
    grpc::ClientContext context;
    EXPECT_EQ(worker_stub->Register(&context, reg, &registered).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    authorize(context);  // a studio token
    EXPECT_EQ(worker_stub->Register(&context, reg, &registered).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    FakeWorker::authorize(context);
    EXPECT_TRUE(worker_stub->Register(&context, reg, &registered).ok());
  }
}

TEST_F(ServerIntegrationTest, TrainingJobLeaseEventsWatchResumeAndFinish) {
  v1::SubmitJobResponse first;
  const std::string job_id = submit_training("train-1", &first);
  EXPECT_TRUE(first.created());
  v1::SubmitJobResponse again;
  EXPECT_EQ(submit_training("train-1", &again), job_id);
  EXPECT_FALSE(again.created());

  // A watcher from the start, reading while the job runs.
  auto watcher = std::async(std::launch::async, [&] {
    grpc::Status status;
    auto events = watch(job_id, 0, &status);
    return std::make_pair(status, events);
  });

  FakeWorker worker(worker_channel());
  auto lease = worker.lease();
  ASSERT_TRUE(lease.has_value());
  EXPECT_EQ(lease->job().id(), job_id);
  EXPECT_EQ(lease->job().attempt(), 1);
  EXPECT_TRUE(lease->resume_checkpoint_artifact_id().empty());
  const auto authorized = [](grpc::ClientContext& c) { FakeWorker::authorize(c); };

  for (int step = 1; step <= 3; ++step) {
    grpc::ClientContext context;
    authorized(context);
    v1::ReportJobEventsRequest report;
    report.set_lease_id(lease->lease_id());
    auto* metrics = report.add_events()->mutable_metrics();
    metrics->set_scope("step");
    metrics->set_step(step);
    (*metrics->mutable_values())["train_loss"] = 1.0 / step;
    report.mutable_progress()->set_step(step);
    report.mutable_progress()->set_steps(3);
    v1::ReportJobEventsResponse ignored;
    ASSERT_TRUE(worker.stub().ReportJobEvents(&context, report, &ignored).ok());
  }
  {
    grpc::ClientContext context;
    authorized(context);
    v1::HeartbeatRequest beat;
    beat.set_worker_id(worker.id());
    beat.add_lease_ids(lease->lease_id());
    v1::HeartbeatResponse response;
    ASSERT_TRUE(worker.stub().Heartbeat(&context, beat, &response).ok());
    EXPECT_EQ(response.lost_lease_ids_size(), 0);
  }
  // A checkpoint in two chunks.
  const std::string checkpoint = std::string(3000, 'w') + "weights";
  v1::Artifact artifact;
  {
    grpc::ClientContext context;
    authorized(context);
    v1::UploadJobArtifactResponse uploaded;
    auto writer = worker.stub().UploadJobArtifact(&context, &uploaded);
    v1::UploadJobArtifactRequest header;
    header.mutable_header()->set_lease_id(lease->lease_id());
    header.mutable_header()->set_kind("checkpoint");
    header.mutable_header()->set_name("epoch-1.ckpt");
    header.mutable_header()->set_total_bytes(checkpoint.size());
    header.mutable_header()->set_sha256(io::sha256_hex(checkpoint));
    header.mutable_header()->set_epoch(1);
    header.mutable_header()->set_step(3);
    ASSERT_TRUE(writer->Write(header));
    v1::UploadJobArtifactRequest chunk;
    chunk.set_chunk(checkpoint.substr(0, 1000));
    ASSERT_TRUE(writer->Write(chunk));
    chunk.set_chunk(checkpoint.substr(1000));
    ASSERT_TRUE(writer->Write(chunk));
    writer->WritesDone();
    const grpc::Status status = writer->Finish();
    ASSERT_TRUE(status.ok()) << status.error_message();
    artifact = uploaded.artifact();
    EXPECT_EQ(artifact.sha256(), io::sha256_hex(checkpoint));
    EXPECT_EQ(artifact.job_id(), job_id);
  }
  {
    grpc::ClientContext context;
    authorized(context);
    v1::FinishJobRequest finish;
    finish.set_lease_id(lease->lease_id());
    finish.set_state(v1::JOB_STATE_SUCCEEDED);
    finish.add_artifact_ids(artifact.id());
    finish.set_model_name("ptcnn-skeleton");
    finish.set_model_artifact_id(artifact.id());
    v1::FinishJobResponse ignored;
    const grpc::Status status = worker.stub().FinishJob(&context, finish, &ignored);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }

  auto [watch_status, events] = watcher.get();
  ASSERT_TRUE(watch_status.ok()) << watch_status.error_message();
  // queued, running, 3 metrics, checkpoint, result, succeeded
  ASSERT_EQ(events.size(), 8u);
  for (std::size_t i = 0; i < events.size(); ++i) EXPECT_EQ(events[i].sequence(), i + 1);
  EXPECT_EQ(events[1].state().state(), v1::JOB_STATE_RUNNING);
  EXPECT_DOUBLE_EQ(events[4].metrics().values().at("train_loss"), 1.0 / 3);
  EXPECT_EQ(events[5].checkpoint().artifact().id(), artifact.id());
  EXPECT_EQ(events[6].result().model_id(), job_id + ":ptcnn-skeleton");
  EXPECT_EQ(events[7].state().state(), v1::JOB_STATE_SUCCEEDED);

  // Reconnecting after sequence 3 gives exactly 4..8, then the stream closes.
  grpc::Status resumed_status;
  const auto resumed = watch(job_id, 3, &resumed_status);
  ASSERT_TRUE(resumed_status.ok());
  ASSERT_EQ(resumed.size(), 5u);
  EXPECT_EQ(resumed.front().sequence(), 4u);
  EXPECT_EQ(resumed.back().sequence(), 8u);

  // The finished lease is stale now.
  {
    grpc::ClientContext context;
    authorized(context);
    v1::ReportJobEventsRequest report;
    report.set_lease_id(lease->lease_id());
    report.add_events()->set_log("too late");
    v1::ReportJobEventsResponse ignored;
    EXPECT_EQ(worker.stub().ReportJobEvents(&context, report, &ignored).error_code(), grpc::StatusCode::ABORTED);
  }

  // The trained model can serve; its checkpoint downloads intact.
  {
    grpc::ClientContext context;
    authorize(context);
    v1::SetServingModelRequest set;
    set.set_skeleton_model_id(job_id + ":ptcnn-skeleton");
    v1::SetServingModelResponse serving;
    const grpc::Status status = rig_->SetServingModel(&context, set, &serving);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(serving.serving().skeleton_model_id(), job_id + ":ptcnn-skeleton");
    EXPECT_EQ(serving.serving().skin_model_id(), std::string("builtin:") + models::kServedSkinModel);
  }
  {
    grpc::ClientContext context;
    authorize(context);
    v1::SetServingModelRequest wrong_kind;
    wrong_kind.set_skin_model_id(job_id + ":ptcnn-skeleton");
    v1::SetServingModelResponse ignored;
    EXPECT_EQ(rig_->SetServingModel(&context, wrong_kind, &ignored).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    grpc::ClientContext context;
    authorize(context);
    v1::DownloadArtifactRequest download;
    download.set_artifact_id(artifact.id());
    download.set_offset(7);
    auto reader = rig_->DownloadArtifact(&context, download);
    v1::ArtifactChunk chunk;
    std::string bytes;
    bool first_chunk = true;
    while (reader->Read(&chunk)) {
      if (first_chunk) {
        EXPECT_EQ(chunk.artifact().sha256(), io::sha256_hex(checkpoint));
      }
      first_chunk = false;
      bytes += chunk.data();
    }
    ASSERT_TRUE(reader->Finish().ok());
    EXPECT_EQ(bytes, checkpoint.substr(7));
  }
  worker_ = std::make_unique<FakeWorker>(worker_channel());
  worker_->serve_predicts();
  v1::PredictResponse response;
  ASSERT_TRUE(predict(tetrahedron(), response).ok());
  EXPECT_EQ(response.model().skeleton_model_id(), job_id + ":ptcnn-skeleton");
  EXPECT_EQ(worker_->last_skeleton_artifact(), artifact.id());
}

TEST_F(ServerIntegrationTest, ASilentPoolLosesItsLeaseAndTheJobResumesFromItsCheckpoint) {
  const std::string job_id = submit_training("lease-test");
  FakeWorker first(worker_channel());
  auto lease = first.lease();
  ASSERT_TRUE(lease.has_value());
  const std::string checkpoint = "checkpoint-bytes";
  std::string checkpoint_id;
  {
    grpc::ClientContext context;
    FakeWorker::authorize(context);
    v1::UploadJobArtifactResponse uploaded;
    auto writer = first.stub().UploadJobArtifact(&context, &uploaded);
    v1::UploadJobArtifactRequest header;
    header.mutable_header()->set_lease_id(lease->lease_id());
    header.mutable_header()->set_kind("checkpoint");
    header.mutable_header()->set_name("step-5.ckpt");
    header.mutable_header()->set_total_bytes(checkpoint.size());
    header.mutable_header()->set_sha256(io::sha256_hex(checkpoint));
    writer->Write(header);
    v1::UploadJobArtifactRequest chunk;
    chunk.set_chunk(checkpoint);
    writer->Write(chunk);
    writer->WritesDone();
    ASSERT_TRUE(writer->Finish().ok());
    checkpoint_id = uploaded.artifact().id();
  }
  // No heartbeats: after lease_timeout_ms (800) the job is queued again.
  FakeWorker second(worker_channel());
  auto next = second.lease(milliseconds(5000));
  ASSERT_TRUE(next.has_value());
  EXPECT_EQ(next->job().id(), job_id);
  EXPECT_EQ(next->job().attempt(), 2);
  EXPECT_EQ(next->resume_checkpoint_artifact_id(), checkpoint_id);
  {
    grpc::ClientContext context;
    FakeWorker::authorize(context);
    v1::FinishJobRequest finish;
    finish.set_lease_id(lease->lease_id());
    finish.set_state(v1::JOB_STATE_SUCCEEDED);
    v1::FinishJobResponse ignored;
    EXPECT_EQ(first.stub().FinishJob(&context, finish, &ignored).error_code(), grpc::StatusCode::ABORTED);
  }
  grpc::ClientContext context;
  v1::GetJobRequest get;
  get.set_job_id(job_id);
  v1::Job job;
  ASSERT_TRUE(rig_->GetJob(&context, get, &job).ok());
  EXPECT_EQ(job.state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(job.attempt(), 2);
}

TEST_F(ServerIntegrationTest, CancelQueuedAtOnceAndRunningThroughTheHeartbeat) {
  const std::string queued = submit_training("cancel-queued");
  {
    grpc::ClientContext context;
    authorize(context);
    v1::CancelJobRequest cancel;
    cancel.set_job_id(queued);
    v1::Job job;
    ASSERT_TRUE(rig_->CancelJob(&context, cancel, &job).ok());
    EXPECT_EQ(job.state(), v1::JOB_STATE_CANCELLED);
  }
  const std::string running = submit_training("cancel-running");
  FakeWorker worker(worker_channel());
  auto lease = worker.lease();
  ASSERT_TRUE(lease.has_value());
  EXPECT_EQ(lease->job().id(), running);
  {
    grpc::ClientContext context;
    authorize(context);
    v1::CancelJobRequest cancel;
    cancel.set_job_id(running);
    v1::Job job;
    ASSERT_TRUE(rig_->CancelJob(&context, cancel, &job).ok());
    EXPECT_EQ(job.state(), v1::JOB_STATE_RUNNING);
  }
  grpc::ClientContext context;
  FakeWorker::authorize(context);
  v1::HeartbeatRequest beat;
  beat.set_worker_id(worker.id());
  beat.add_lease_ids(lease->lease_id());
  v1::HeartbeatResponse response;
  ASSERT_TRUE(worker.stub().Heartbeat(&context, beat, &response).ok());
  ASSERT_EQ(response.cancel_lease_ids_size(), 1);
  EXPECT_EQ(response.cancel_lease_ids(0), lease->lease_id());
}

TEST_F(ServerIntegrationTest, JobsAndEventsSurviveARestartOnTheSameDataDirectory) {
  const std::string job_id = submit_training("durable");
  server_->shutdown();
  server_.reset();
  start();
  grpc::Status status;
  // Still queued: the watch would stay open, so read with a short deadline.
  const auto events = watch(job_id, 0, &status, milliseconds(300));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].state().state(), v1::JOB_STATE_QUEUED);
  v1::SubmitJobResponse again;
  EXPECT_EQ(submit_training("durable", &again), job_id);
  EXPECT_FALSE(again.created());
}

TEST_F(ServerIntegrationTest, MetricsEndpointServesTheExpectedSeries) {
  server_->shutdown();
  server_.reset();
  start(/*with_metrics=*/true);
  v1::PredictResponse response;
  v1::PredictRequest bad = tetrahedron();
  bad.mutable_mesh()->mutable_arrays()->clear_vertices();
  EXPECT_EQ(predict(bad, response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  worker_ = std::make_unique<FakeWorker>(worker_channel());
  worker_->serve_predicts();
  ASSERT_TRUE(predict(tetrahedron(), response).ok());
  submit_training("metrics-job");
  std::string text;
  ASSERT_TRUE(eventually([&] {
    text = scrape_metrics();
    return text.find("autorig_workers_connected 1") != std::string::npos;
  })) << text;
  for (const char* expected :
       {"autorig_grpc_requests_total{code=\"INVALID_ARGUMENT\",method=\"autorig.v1.RigService/Predict\"} 1",
        "autorig_grpc_requests_total{code=\"OK\",method=\"autorig.v1.RigService/Predict\"} 1",
        "autorig_grpc_request_duration_seconds_bucket{method=\"autorig.v1.RigService/Predict\",le=\"0.001\"}",
        "autorig_predict_batch_size_count 1", "autorig_predict_queue_wait_seconds_count 1",
        "autorig_predict_queue_depth 0", "autorig_worker_ranks_connected 2", "autorig_jobs{state=\"JOB_STATE_QUEUED\"} 1",
        "autorig_checkpoints_written_total 0", "autorig_uploaded_bytes_total 0"})
    EXPECT_NE(text.find(expected), std::string::npos) << "missing: " << expected << "\n" << text;
}

TEST_F(ServerIntegrationTest, ShutdownDrainsQueuedPredictsAndRefusesNewOnes) {
  std::vector<std::future<grpc::Status>> queued;
  for (int i = 0; i < 3; ++i)
    queued.push_back(std::async(std::launch::async, [this] {
      v1::PredictResponse response;
      return predict(tetrahedron(), response);
    }));
  ASSERT_TRUE(eventually([&] { return server_->dispatcher().queued() == 3; }));
  auto stopping = std::async(std::launch::async, [this] { server_->shutdown(); });
  // Draining: a new Predict is refused, the queued ones wait for a worker.
  v1::PredictResponse response;
  ASSERT_TRUE(eventually([&] {
    return predict(tetrahedron(), response, milliseconds(200)).error_code() == grpc::StatusCode::UNAVAILABLE;
  }));
  worker_ = std::make_unique<FakeWorker>(worker_channel());
  worker_->serve_predicts();
  for (auto& q : queued) EXPECT_TRUE(q.get().ok());
  stopping.get();
  EXPECT_EQ(worker_->items_computed(), 3);
  worker_.reset();
}

TEST_F(ServerIntegrationTest, ResultsMayArriveInSeveralCompletePredictCalls) {
  auto a = std::async(std::launch::async, [this] {
    v1::PredictResponse response;
    return std::make_pair(predict(tetrahedron("first"), response), response);
  });
  auto b = std::async(std::launch::async, [this] {
    v1::PredictResponse response;
    return std::make_pair(predict(tetrahedron("second"), response), response);
  });
  ASSERT_TRUE(eventually([&] { return server_->dispatcher().queued() == 2; }));
  FakeWorker worker(worker_channel());
  v1::PullWorkResponse work;
  ASSERT_TRUE(worker.pull(work, false, 2000));
  ASSERT_TRUE(work.has_predict());
  ASSERT_EQ(work.predict().items_size(), 2);
  {
    // Another registered worker cannot answer (forge) a batch leased to this one.
    FakeWorker other(worker_channel());
    v1::CompletePredictRequest forged;
    forged.set_worker_id(other.id());
    forged.set_batch_id(work.predict().batch_id());
    forged.add_results()->set_request_id("first");
    grpc::ClientContext context;
    FakeWorker::authorize(context);
    v1::CompletePredictResponse ignored;
    const grpc::Status refused = other.stub().CompletePredict(&context, forged, &ignored);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::PERMISSION_DENIED) << refused.error_message();
  }
  for (const char* id : {"second", "first"}) {  // one call per item
    v1::CompletePredictRequest done;
    done.set_worker_id(worker.id());
    done.set_batch_id(work.predict().batch_id());
    auto* result = done.add_results();
    result->set_request_id(id);
    if (std::string(id) == "first") {
      result->set_error_code(static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
      result->set_error_message("worker says no");
    } else {
      for (int j = 0; j < 66; ++j) result->mutable_response()->add_joints(1.f);
    }
    grpc::ClientContext context;
    FakeWorker::authorize(context);
    v1::CompletePredictResponse ignored;
    ASSERT_TRUE(worker.stub().CompletePredict(&context, done, &ignored).ok());
  }
  const auto first = a.get();
  const auto second = b.get();
  EXPECT_EQ(first.first.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(first.first.error_message(), "worker says no");
  ASSERT_TRUE(second.first.ok());
  EXPECT_EQ(second.second.batch_size(), 2u);
  // The batch is gone once every item is answered.
  grpc::ClientContext context;
  FakeWorker::authorize(context);
  v1::CompletePredictRequest late;
  late.set_worker_id(worker.id());
  late.set_batch_id(work.predict().batch_id());
  v1::CompletePredictResponse ignored;
  EXPECT_EQ(worker.stub().CompletePredict(&context, late, &ignored).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServerIntegrationTest, ServesTlsWithTheGivenCertificate) {
  server_->shutdown();
  server_.reset();
  start(/*with_metrics=*/false, /*with_tls=*/true);
  const std::string target = "127.0.0.1:" + std::to_string(server_->port());
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = certificate_pem_;
  grpc::ChannelArguments args;
  args.SetSslTargetNameOverride("localhost");
  auto secure = v1::RigService::NewStub(grpc::CreateCustomChannel(target, grpc::SslCredentials(ssl), args));
  {
    grpc::ClientContext context;
    context.set_deadline(in(milliseconds(5000)));
    v1::ListModelsResponse models;
    const grpc::Status status = secure->ListModels(&context, v1::ListModelsRequest(), &models);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_GE(models.models_size(), 5);
  }
  auto plain = v1::RigService::NewStub(grpc::CreateChannel(target, grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  context.set_deadline(in(milliseconds(1000)));
  v1::ListModelsResponse models;
  EXPECT_FALSE(plain->ListModels(&context, v1::ListModelsRequest(), &models).ok());
}

}  // namespace
}  // namespace autorig::server
