// rigctl's client layer (client/service_client.h, predict_output.h, job_watch.h,
// artifact_commands.h, sha256.h, http_get.h) against an in-process fake RigService on
// 127.0.0.1:0 whose streams break on purpose: WatchJob reconnects after its last sequence
// and delivers every event once; a download resumes by offset and checks the sha256.
#include "client/artifact_commands.h"
#include "client/http_get.h"
#include "client/job_watch.h"
#include "client/predict_output.h"
#include "client/service_client.h"
#include "core/io/sha256.h"

#include "core/mesh/competition_export.h"
#include "core/rig/skeleton.h"

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

// Events 1..kEvents of job "j"; every WatchJob call sends at most two, then fails
// UNAVAILABLE (the last call ends OK once the job is done).  Downloads break after one chunk.
class FakeRigService final : public v1::RigService::Service {
 public:
  static constexpr std::uint64_t kEvents = 7;
  std::string artifact_bytes = std::string(3000, 'a') + std::string(3000, 'b');
  std::atomic<int> watch_calls{0}, download_calls{0};
  std::string last_authorization;

  grpc::Status WatchJob(grpc::ServerContext* ctx, const v1::WatchJobRequest* r,
                        grpc::ServerWriter<v1::JobEvent>* w) override {
    ++watch_calls;
    auto md = ctx->client_metadata().find("authorization");
    if (md != ctx->client_metadata().end()) last_authorization = std::string(md->second.data(), md->second.size());
    if (r->job_id() != "j") return {grpc::StatusCode::NOT_FOUND, "no job " + r->job_id()};
    std::uint64_t s = r->after_sequence();
    for (int sent = 0; sent < 2 && s < kEvents; ++sent) {
      v1::JobEvent e;
      e.set_job_id("j");
      e.set_sequence(++s);
      if (s == kEvents) e.mutable_state()->set_state(v1::JOB_STATE_SUCCEEDED);
      else e.mutable_metrics()->set_step(static_cast<std::int64_t>(s));
      w->Write(e);
    }
    if (s < kEvents) return {grpc::StatusCode::UNAVAILABLE, "stream broken on purpose"};
    return grpc::Status::OK;
  }

  grpc::Status GetJob(grpc::ServerContext*, const v1::GetJobRequest* r, v1::Job* job) override {
    job->set_id(r->job_id());
    job->set_state(v1::JOB_STATE_SUCCEEDED);
    job->set_last_sequence(kEvents);
    return grpc::Status::OK;
  }

  grpc::Status DownloadArtifact(grpc::ServerContext*, const v1::DownloadArtifactRequest* r,
                                grpc::ServerWriter<v1::ArtifactChunk>* w) override {
    ++download_calls;
    if (r->artifact_id() != "a1") return {grpc::StatusCode::NOT_FOUND, "no artifact"};
    v1::ArtifactChunk first;
    first.mutable_artifact()->set_id("a1");
    first.mutable_artifact()->set_bytes(artifact_bytes.size());
    first.mutable_artifact()->set_sha256(corrupt ? std::string(64, '0') : io::sha256_hex(artifact_bytes));
    w->Write(first);
    // One 1000-byte chunk a call, then the stream "breaks" until the end is reached.
    const std::uint64_t off = r->offset();
    if (off >= artifact_bytes.size()) return grpc::Status::OK;
    v1::ArtifactChunk c;
    c.set_offset(off);
    c.set_data(artifact_bytes.substr(off, 1000));
    w->Write(c);
    return off + 1000 >= artifact_bytes.size() ? grpc::Status::OK
                                               : grpc::Status(grpc::StatusCode::UNAVAILABLE, "broken on purpose");
  }

  grpc::Status UploadDataset(grpc::ServerContext*, grpc::ServerReader<v1::UploadDatasetRequest>* reader,
                             v1::UploadDatasetResponse* response) override {
    v1::UploadDatasetRequest m;
    std::string header_sha, data;
    std::uint64_t total = 0;
    while (reader->Read(&m)) {
      if (m.has_header()) {
        header_sha = m.header().sha256();
        total = m.header().total_bytes();
      } else {
        data += m.chunk();
      }
    }
    if (data.size() != total || io::sha256_hex(data) != header_sha) return {grpc::StatusCode::INVALID_ARGUMENT, "mismatch"};
    response->mutable_artifact()->set_id("uploaded");
    response->mutable_artifact()->set_bytes(data.size());
    return grpc::Status::OK;
  }

  bool corrupt = false;
};

class ClientLayer : public ::testing::Test {
 protected:
  void SetUp() override {
    grpc::ServerBuilder b;
    b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
    b.RegisterService(&fake_);
    server_ = b.BuildAndStart();
    ASSERT_GT(port_, 0);
    client_ = std::make_unique<ServiceClient>(
        ConnectionOptions{"127.0.0.1:" + std::to_string(port_), "tok", "", 10, false});
    dir_ = fs::temp_directory_path() / ("autorig-client-test-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    server_->Shutdown();
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  FakeRigService fake_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  std::unique_ptr<ServiceClient> client_;
  fs::path dir_;
};

TEST_F(ClientLayer, WatchReconnectsAfterTheLastSequenceAndDeliversEveryEventOnce) {
  std::vector<std::uint64_t> seen;
  WatchOptions o;
  o.reconnect_for_seconds = 30;
  const WatchOutcome out = watch_job(*client_, "j", o, [&](const v1::JobEvent& e) { seen.push_back(e.sequence()); });
  ASSERT_EQ(seen.size(), FakeRigService::kEvents);
  for (std::size_t i = 0; i < seen.size(); ++i) EXPECT_EQ(seen[i], i + 1);
  EXPECT_EQ(out.last_sequence, FakeRigService::kEvents);
  EXPECT_EQ(out.gaps, 0u);
  EXPECT_EQ(out.reconnects, 3);  // 2 + 2 + 2 + 1 events
  EXPECT_EQ(out.job.state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(fake_.last_authorization, "Bearer tok");
}

TEST_F(ClientLayer, WatchStartsAfterTheGivenSequence) {
  std::vector<std::uint64_t> seen;
  WatchOptions o;
  o.after_sequence = 5;
  watch_job(*client_, "j", o, [&](const v1::JobEvent& e) { seen.push_back(e.sequence()); });
  EXPECT_EQ(seen, (std::vector<std::uint64_t>{6, 7}));
}

TEST_F(ClientLayer, WatchOfAnUnknownJobIsNotFoundAtOnce) {
  try {
    watch_job(*client_, "nope", {}, [](const v1::JobEvent&) {});
    FAIL() << "no error";
  } catch (const RpcError& e) {
    EXPECT_EQ(e.status().error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(exit_code_for(e.status().error_code()), exit_code::kNotFound);
    EXPECT_EQ(fake_.watch_calls.load(), 1) << "NOT_FOUND is not retried";
  }
}

TEST_F(ClientLayer, DownloadResumesByOffsetAndChecksTheDigest) {
  const std::string path = (dir_ / "out.bin").string();
  const v1::Artifact a = download_artifact(*client_, "a1", path);
  EXPECT_EQ(a.bytes(), fake_.artifact_bytes.size());
  EXPECT_EQ(read_file_bytes(path), fake_.artifact_bytes);
  EXPECT_EQ(fake_.download_calls.load(), 6);  // one chunk a call
  EXPECT_FALSE(fs::exists(path + ".part"));
}

TEST_F(ClientLayer, DownloadContinuesAnEarlierPartialFile) {
  const std::string path = (dir_ / "resumed.bin").string();
  {
    std::ofstream f(path + ".part", std::ios::binary);
    f << fake_.artifact_bytes.substr(0, 4000);
  }
  download_artifact(*client_, "a1", path);
  EXPECT_EQ(read_file_bytes(path), fake_.artifact_bytes);
  EXPECT_EQ(fake_.download_calls.load(), 2);  // offsets 4000 and 5000
}

TEST_F(ClientLayer, ADigestMismatchFailsAndRemovesThePartialFile) {
  fake_.corrupt = true;
  const std::string path = (dir_ / "bad.bin").string();
  EXPECT_THROW(download_artifact(*client_, "a1", path), CommandError);
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".part"));
}

TEST_F(ClientLayer, UploadSendsTheHeaderDigestAndEveryByte) {
  const std::string path = (dir_ / "data.bin").string();
  std::string bytes;
  for (int i = 0; i < (3 << 20) + 17; ++i) bytes += static_cast<char>(i * 31);
  {
    std::ofstream f(path, std::ios::binary);
    f << bytes;
  }
  const v1::Artifact a = upload_dataset(*client_, path);
  EXPECT_EQ(a.id(), "uploaded");
  EXPECT_EQ(a.bytes(), bytes.size());
}

TEST(ServiceClient, ExitCodesHaveOneMeaningEach) {
  EXPECT_EQ(exit_code_for(grpc::StatusCode::OK), 0);
  EXPECT_EQ(exit_code_for(grpc::StatusCode::INVALID_ARGUMENT), 3);
  EXPECT_EQ(exit_code_for(grpc::StatusCode::FAILED_PRECONDITION), 3);
  EXPECT_EQ(exit_code_for(grpc::StatusCode::NOT_FOUND), 4);
  EXPECT_EQ(exit_code_for(grpc::StatusCode::UNAVAILABLE), 5);
  EXPECT_EQ(exit_code_for(grpc::StatusCode::DEADLINE_EXCEEDED), 5);
  EXPECT_EQ(exit_code_for(grpc::StatusCode::UNAUTHENTICATED), 6);
  EXPECT_EQ(exit_code_for(grpc::StatusCode::RESOURCE_EXHAUSTED), 7);
  EXPECT_EQ(exit_code_for(grpc::StatusCode::INTERNAL), 1);
}

TEST(ServiceClient, MessagesSayWhatToDo) {
  const ConnectionOptions o{"h:1", "", "", 5, false};
  EXPECT_NE(describe_status({grpc::StatusCode::UNAVAILABLE, "x"}, "Predict", o).find("rigctl serve"), std::string::npos);
  EXPECT_NE(describe_status({grpc::StatusCode::UNAUTHENTICATED, ""}, "SubmitJob", o).find("--token"), std::string::npos);
  const std::string m = describe_status({grpc::StatusCode::INVALID_ARGUMENT, "mesh: no faces"}, "Predict a.obj", o);
  EXPECT_NE(m.find("Predict a.obj"), std::string::npos);
  EXPECT_NE(m.find("mesh: no faces"), std::string::npos);
  // A message over the size limit cannot be retried into success: the hint names the way that can.
  const std::string big = describe_status(
      {grpc::StatusCode::RESOURCE_EXHAUSTED, "Received message larger than max (71000000 vs. 67108864)"}, "Predict", o);
  EXPECT_NE(big.find("predict-job"), std::string::npos) << big;
  EXPECT_EQ(big.find("retry later"), std::string::npos) << big;
  EXPECT_NE(describe_status({grpc::StatusCode::RESOURCE_EXHAUSTED, "predict queue is full"}, "Predict", o).find("retry later"),
            std::string::npos);
}

TEST(ServiceClient, ConnectionFlagsAreTakenFromAnywhereAndTheEnvironmentFillsIn) {
  ::setenv("AUTORIG_SERVER", "env-host:7", 1);
  ::setenv("AUTORIG_TOKEN", "env-token", 1);
  std::vector<std::string> args = {"a.glb", "--json", "-o", "x.glb", "--timeout", "2.5"};
  ConnectionOptions o = take_connection_options(args);
  EXPECT_EQ(args, (std::vector<std::string>{"a.glb", "-o", "x.glb"}));
  EXPECT_EQ(o.server, "env-host:7");
  EXPECT_EQ(o.token, "env-token");
  EXPECT_TRUE(o.json);
  EXPECT_DOUBLE_EQ(o.timeout_seconds, 2.5);
  args = {"--server", "h:2", "--token", "t"};
  o = take_connection_options(args);
  EXPECT_TRUE(args.empty());
  EXPECT_EQ(o.server, "h:2");
  EXPECT_EQ(o.token, "t");
  ::unsetenv("AUTORIG_SERVER");
  ::unsetenv("AUTORIG_TOKEN");
  args = {};
  EXPECT_EQ(take_connection_options(args).server, kDefaultServer);
  args = {"--timeout", "-1"};
  EXPECT_THROW(take_connection_options(args), std::invalid_argument);
  args = {"--server"};
  EXPECT_THROW(take_connection_options(args), std::invalid_argument);
}

v1::PredictResponse response_with_skin(std::uint32_t vertices, std::uint32_t k) {
  v1::PredictResponse r;
  for (int j = 0; j < rig::kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) r.add_joints(static_cast<float>(j) + 0.1f * static_cast<float>(c));
  r.mutable_skin()->set_vertex_count(vertices);
  r.mutable_skin()->set_k(k);
  for (std::uint32_t v = 0; v < vertices; ++v) {
    r.mutable_skin()->add_joints(v % 22);
    r.mutable_skin()->add_weights(0.75f);
    r.mutable_skin()->add_joints((v + 5) % 22);
    r.mutable_skin()->add_weights(0.25f);
  }
  return r;
}

TEST(PredictOutput, SparseSkinBecomesDense) {
  const rig::StandardRig rig = rig_from_response(response_with_skin(30, 2), 30);
  ASSERT_EQ(rig.skin.rows(), 22);
  ASSERT_EQ(rig.skin.cols(), 30);
  for (int v = 0; v < 30; ++v) {
    EXPECT_FLOAT_EQ(rig.skin(v % 22, v), 0.75f);
    EXPECT_FLOAT_EQ(rig.skin((v + 5) % 22, v), 0.25f);
    EXPECT_FLOAT_EQ(rig.skin.col(v).sum(), 1.0f);
  }
  EXPECT_FLOAT_EQ(rig.joints(2, 21), 21.2f);
}

TEST(PredictOutput, AMalformedResponseIsAnErrorNotACrash) {
  EXPECT_THROW(rig_from_response(response_with_skin(30, 2), 31), CommandError);  // vertex count
  v1::PredictResponse r = response_with_skin(3, 2);
  r.mutable_skin()->set_joints(1, 22);  // joint out of range
  EXPECT_THROW(rig_from_response(r, 3), CommandError);
  r = response_with_skin(3, 2);
  r.mutable_joints()->RemoveLast();
  EXPECT_THROW(rig_from_response(r, 3), CommandError);
  r = response_with_skin(3, 2);
  r.mutable_skin()->set_k(3);  // V·k entries missing
  EXPECT_THROW(rig_from_response(r, 3), CommandError);
}

TEST(PredictOutput, CompetitionLayoutIsInTheNormalizedCube) {
  // A 2 × 4 × 1 box with 8 corners, offset from the origin: centre (11, 22, 33), scale 2.
  std::ostringstream obj;
  for (int i = 0; i < 8; ++i)
    obj << "v " << 10 + 2 * (i & 1) << " " << 20 + 4 * ((i >> 1) & 1) << " " << 32.5 + ((i >> 2) & 1) << "\n";
  obj << "f 1 2 4\nf 1 4 3\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 4 8\nf 3 8 7\nf 1 3 7\nf 1 7 5\nf 2 4 8\nf 2 8 6\n";
  v1::PredictResponse r = response_with_skin(8, 2);
  for (int j = 0; j < rig::kNumJoints; ++j) {  // every joint at the box's centre + (0, 1, 0)
    r.set_joints(3 * j, 11.0f);
    r.set_joints(3 * j + 1, 23.0f);
    r.set_joints(3 * j + 2, 33.0f);
  }
  const std::string dir = (fs::temp_directory_path() / ("autorig-layout-" + std::to_string(::getpid()))).string();
  write_competition_layout(dir, r, obj.str(), "box.obj");
  auto back = mesh::read_competition_prediction(dir);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_NEAR(back->vertices.row(1).maxCoeff(), 1.0f, 1e-6f);
  EXPECT_NEAR(back->vertices.row(1).minCoeff(), -1.0f, 1e-6f);
  EXPECT_NEAR(back->vertices.row(0).maxCoeff(), 0.5f, 1e-6f);
  EXPECT_NEAR(back->joints(1, 0), 0.5f, 1e-6f);  // (23 − 22) / 2
  EXPECT_NEAR(back->joints(0, 0), 0.0f, 1e-6f);
  EXPECT_EQ(back->skin.cols(), 8);
  std::error_code ec;
  fs::remove_all(dir, ec);
}

TEST(Sha256, KnownDigests) {
  EXPECT_EQ(io::sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(io::sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  io::Sha256 h;
  h.update("a");
  h.update("bc");
  EXPECT_EQ(h.hex_digest(), io::sha256_hex("abc"));
}

TEST(HttpGet, PrometheusSamplesAndQueryEncoding) {
  const std::string text =
      "# HELP autorig_workers_connected x\nautorig_workers_connected_extra 9\nautorig_workers_connected 2\n";
  EXPECT_EQ(prometheus_sample(text, "autorig_workers_connected"), 2.0);
  EXPECT_FALSE(prometheus_sample(text, "autorig_missing"));
  EXPECT_EQ(url_encode("up{job=\"a b\"}"), "up%7Bjob%3D%22a%20b%22%7D");
  EXPECT_FALSE(http_get("127.0.0.1:1", "/", 1.0)) << "nothing listens on port 1";
}

TEST(JobWatch, StateNames) {
  v1::JobState s;
  EXPECT_TRUE(parse_state("running", &s));
  EXPECT_EQ(s, v1::JOB_STATE_RUNNING);
  EXPECT_EQ(state_name(v1::JOB_STATE_CANCELLED), "cancelled");
  EXPECT_FALSE(parse_state("sleeping", &s));
  EXPECT_FALSE(parse_state("unspecified", &s));
  EXPECT_TRUE(terminal(v1::JOB_STATE_FAILED));
  EXPECT_FALSE(terminal(v1::JOB_STATE_QUEUED));
}

}  // namespace
}  // namespace autorig::client
