// What the server keeps and how long a request may hold it, through its gRPC API (issue 15
// items 2, 5 and 7): DeleteJob, DeleteArtifact, the storage quota, idle uploads cut off with
// nothing left behind, orphan files collected at start, WatchJob's maximum age, a file that
// hangs assimp killed in its sandbox.  rig-server
// in process on 127.0.0.1:0 (loopback, no tokens); about two seconds.
#include "autorig/v1/rig_service.grpc.pb.h"
#include "core/io/sha256.h"
#include "server/server.h"
#include "tests/server/test_dirs.h"

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

namespace autorig::server {
namespace {

namespace fs = std::filesystem;
namespace v1 = ::autorig::v1;
using std::chrono::milliseconds;

class ServerLimitsTest : public ::testing::Test {
 protected:
  void SetUp() override { start(); }
  void TearDown() override {
    if (server_) server_->shutdown();
  }

  void start() {
    ServerOptions options;
    options.listen = "127.0.0.1:0";
    options.data_dir = dir_.path() / "data";
    options.config.upload_idle_timeout_ms = 300;
    options.config.max_stored_bytes = 1000;
    options.config.max_watch_ms = 300;
    options.config.import_timeout_ms = 500;
    options.config.drain_timeout_ms = 100;
    options.config.shutdown_grace_ms = 100;
    auto server = RigServer::start(options);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    rig_ = v1::RigService::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port()),
                                                       grpc::InsecureChannelCredentials()));
  }

  void restart() {
    server_->shutdown();
    server_.reset();
    start();
  }

  // An upload of `bytes` bytes; with `stall_after` ≥ 0, that many bytes are sent and then
  // nothing (no WritesDone) for `stall`.
  grpc::Status upload(std::size_t bytes, v1::Artifact* out = nullptr, long stall_after = -1,
                      milliseconds stall = milliseconds(0)) {
    const std::string data(bytes, 'd');
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + milliseconds(10000));
    v1::UploadDatasetResponse response;
    auto writer = rig_->UploadDataset(&context, &response);
    v1::UploadDatasetRequest header;
    header.mutable_header()->set_name("meshes.zip");
    header.mutable_header()->set_total_bytes(bytes);
    header.mutable_header()->set_sha256(io::sha256_hex(data));
    writer->Write(header);
    v1::UploadDatasetRequest chunk;
    if (stall_after >= 0) {
      chunk.set_chunk(data.substr(0, static_cast<std::size_t>(stall_after)));
      writer->Write(chunk);
      std::this_thread::sleep_for(stall);
    } else {
      chunk.set_chunk(data);
      writer->Write(chunk);
    }
    writer->WritesDone();
    const grpc::Status status = writer->Finish();
    if (out != nullptr) *out = response.artifact();
    return status;
  }

  std::size_t files_in(const std::string& sub) const {
    std::size_t n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_.path() / "data" / sub)) ++n;
    return n;
  }

  std::string submit(const std::string& key) {
    grpc::ClientContext context;
    v1::SubmitJobRequest request;
    request.set_idempotency_key(key);
    request.mutable_spec()->mutable_train()->set_model("ptcnn-skeleton");
    v1::SubmitJobResponse submitted;
    EXPECT_TRUE(rig_->SubmitJob(&context, request, &submitted).ok());
    return submitted.job_id();
  }

  bool serving() {
    grpc::ClientContext context;
    v1::ListModelsResponse models;
    return rig_->ListModels(&context, v1::ListModelsRequest(), &models).ok();
  }

  testing::TempDir dir_;
  std::unique_ptr<RigServer> server_;
  std::unique_ptr<v1::RigService::Stub> rig_;
};

TEST_F(ServerLimitsTest, QuotaIdleUploadsAndDeleteArtifact) {
  v1::Artifact first;
  ASSERT_TRUE(upload(600, &first).ok());
  // 600 stored + 500 > max_stored_bytes 1000: refused before any byte is written.
  const grpc::Status over = upload(500);
  EXPECT_EQ(over.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(over.error_message().find("max_stored_bytes"), std::string::npos) << over.error_message();

  // A client that goes silent mid-upload is cut off after upload_idle_timeout_ms (300 ms),
  // its partial file removed, and its bytes no longer reserved.
  const auto begin = std::chrono::steady_clock::now();
  const grpc::Status idle = upload(300, nullptr, 10, milliseconds(1500));
  EXPECT_EQ(idle.error_code(), grpc::StatusCode::CANCELLED) << idle.error_message();
  EXPECT_LT(std::chrono::steady_clock::now() - begin, milliseconds(5000));
  EXPECT_EQ(files_in("tmp"), 0u);
  EXPECT_EQ(files_in("artifacts"), 1u);
  EXPECT_TRUE(serving());
  EXPECT_TRUE(upload(300).ok());  // 600 + 300 fits: the stalled upload's reservation is gone

  grpc::ClientContext context;
  v1::DeleteArtifactRequest del;
  del.set_artifact_id(first.id());
  v1::DeleteArtifactResponse deleted;
  ASSERT_TRUE(rig_->DeleteArtifact(&context, del, &deleted).ok());
  EXPECT_EQ(deleted.freed_bytes(), 600u);
  EXPECT_FALSE(fs::exists(dir_.path() / "data" / "artifacts" / first.id()));
  EXPECT_TRUE(upload(600).ok());  // room again
  grpc::ClientContext again;
  EXPECT_EQ(rig_->DeleteArtifact(&again, del, &deleted).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServerLimitsTest, DeleteJobAfterItEndsAndOrphansGoAtRestart) {
  const std::string job_id = submit("k");
  v1::DeleteJobRequest del;
  del.set_job_id(job_id);
  v1::DeleteJobResponse deleted;
  {
    grpc::ClientContext context;
    const grpc::Status queued = rig_->DeleteJob(&context, del, &deleted);
    EXPECT_EQ(queued.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(queued.error_message().find("cancel it"), std::string::npos) << queued.error_message();
  }
  {
    grpc::ClientContext context;
    v1::CancelJobRequest cancel;
    cancel.set_job_id(job_id);
    v1::Job job;
    ASSERT_TRUE(rig_->CancelJob(&context, cancel, &job).ok());
  }
  {
    grpc::ClientContext context;
    ASSERT_TRUE(rig_->DeleteJob(&context, del, &deleted).ok());
  }
  {
    grpc::ClientContext context;
    v1::GetJobRequest get;
    get.set_job_id(job_id);
    v1::Job job;
    EXPECT_EQ(rig_->GetJob(&context, get, &job).error_code(), grpc::StatusCode::NOT_FOUND);
  }
  // A file no row records (a crash between rename and insert) is gone after a restart.
  v1::Artifact kept;
  ASSERT_TRUE(upload(100, &kept).ok());
  std::ofstream(dir_.path() / "data" / "artifacts" / "art-orphan") << "left by a crash";
  restart();
  EXPECT_FALSE(fs::exists(dir_.path() / "data" / "artifacts" / "art-orphan"));
  EXPECT_TRUE(fs::exists(dir_.path() / "data" / "artifacts" / kept.id()));
  EXPECT_TRUE(serving());
}

// A queued job's watch would stay open for ever; at max_watch_ms (300 ms) it ends
// UNAVAILABLE, which `rigctl watch` resumes from after_sequence.
TEST_F(ServerLimitsTest, AWatchOlderThanMaxWatchMsEndsUnavailable) {
  const std::string job_id = submit("watched");
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + milliseconds(10000));
  v1::WatchJobRequest request;
  request.set_job_id(job_id);
  const auto begin = std::chrono::steady_clock::now();
  auto reader = rig_->WatchJob(&context, request);
  v1::JobEvent event;
  int events = 0;
  while (reader->Read(&event)) ++events;
  const grpc::Status status = reader->Finish();
  EXPECT_EQ(events, 1);  // QUEUED
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_NE(status.error_message().find("max_watch_ms"), std::string::npos) << status.error_message();
  EXPECT_LT(std::chrono::steady_clock::now() - begin, milliseconds(5000));
  EXPECT_TRUE(serving());
}

// A 335-byte PLY on which assimp never returns (tests/fixtures/hostile, found by
// fuzz_assimp): with two decode threads, two of these used to stop all decoding for good.
// The answer is INVALID_ARGUMENT, not DEADLINE_EXCEEDED: the same file would time out again.
TEST_F(ServerLimitsTest, AMeshThatHangsTheImporterIsRefusedAndDecodingGoesOn) {
  std::ifstream in(std::string(AUTORIG_FIXTURE_DIR) + "/hostile/assimp_hang.ply", std::ios::binary);
  std::stringstream ply;
  ply << in.rdbuf();
  v1::PredictRequest request;
  request.mutable_mesh()->mutable_file()->set_data(ply.str());
  request.mutable_mesh()->mutable_file()->set_format_hint("ply");
  std::vector<grpc::Status> answers(3);
  std::vector<std::thread> clients;
  const auto begin = std::chrono::steady_clock::now();
  for (grpc::Status& status : answers)  // more than the decode threads
    clients.emplace_back([&] {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + milliseconds(20000));
      v1::PredictResponse response;
      status = rig_->Predict(&context, request, &response);
    });
  for (std::thread& t : clients) t.join();
  for (const grpc::Status& status : answers) {
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    EXPECT_NE(status.error_message().find("import_timeout_ms"), std::string::npos) << status.error_message();
  }
  EXPECT_LT(std::chrono::steady_clock::now() - begin, milliseconds(10000));
  // Decoding still works: a bad OBJ is refused by its importer at once.
  request.mutable_mesh()->mutable_file()->set_data("v 0 0 0\nf 1 2 3\n");
  request.mutable_mesh()->mutable_file()->set_format_hint("obj");
  grpc::ClientContext context;
  v1::PredictResponse response;
  EXPECT_EQ(rig_->Predict(&context, request, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

}  // namespace
}  // namespace autorig::server
