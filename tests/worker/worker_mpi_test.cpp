// rig-worker end to end under `mpirun -np 2` (label mpi), against a fake WorkerService in
// this process (127.0.0.1, port 0): a predict batch of 3 meshes is split over the 2 ranks
// (shares of 2 and 1) and comes back complete, in order, through CompletePredict; the
// skeleton model is a builtin from --models-dir, the skin model an artifact fetched in
// chunks with its sha256; SIGTERM then stops the pool cleanly.
#include "tests/worker/worker_test_support.h"

#include "autorig/v1/worker_service.grpc.pb.h"
#include "core/io/npz_writer.h"
#include "core/mesh/import.h"
#include "core/train/trainer.h"
#include "tests/train/tiny_config.h"
#include "core/rig/skeleton.h"
#include "core/io/sha256.h"

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <csignal>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <deque>
#include <iostream>
#include <map>
#include <mutex>
#include <set>
#include <spawn.h>
#include <sstream>
#include <sys/wait.h>
#include <thread>

extern char** environ;

namespace autorig::worker {
namespace {
namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class FakeWorkerService final : public v1::WorkerService::Service {
 public:
  FakeWorkerService(std::deque<v1::PullWorkResponse> work, std::map<std::string, std::string> artifacts)
      : work_(std::move(work)), artifacts_(std::move(artifacts)) {}

  grpc::Status Register(grpc::ServerContext*, const v1::RegisterRequest* request,
                        v1::RegisterResponse* response) override {
    std::lock_guard lock(mu_);
    registration_ = *request;
    response->set_worker_id("w-test");
    response->set_heartbeat_interval_ms(200);
    response->set_lease_timeout_ms(2000);
    response->set_max_batch_size(8);
    return grpc::Status::OK;
  }
  grpc::Status PullWork(grpc::ServerContext*, const v1::PullWorkRequest* request,
                        v1::PullWorkResponse* response) override {
    {
      std::lock_guard lock(mu_);
      ++pulls_;
      if (request->worker_id() != "w-test") return {grpc::StatusCode::NOT_FOUND, "unknown worker"};
      if (!request->accept_jobs()) ++pulls_refusing_jobs_;
      if (!work_.empty()) {
        *response = std::move(work_.front());
        work_.pop_front();
        return grpc::Status::OK;
      }
    }
    std::this_thread::sleep_for(std::min<std::chrono::milliseconds>(std::chrono::milliseconds(request->wait_ms()), 200ms));
    return grpc::Status::OK;
  }
  grpc::Status CompletePredict(grpc::ServerContext*, const v1::CompletePredictRequest* request,
                               v1::CompletePredictResponse*) override {
    std::lock_guard lock(mu_);
    completed_.push_back(*request);
    cv_.notify_all();
    return grpc::Status::OK;
  }
  grpc::Status Heartbeat(grpc::ServerContext*, const v1::HeartbeatRequest* request,
                         v1::HeartbeatResponse* response) override {
    std::lock_guard lock(mu_);
    ++heartbeats_;
    for (const std::string& lease : request->lease_ids()) {
      heartbeat_leases_.insert(lease);
      if (cancel_.contains(lease)) response->add_cancel_lease_ids(lease);
      if (lost_.contains(lease)) response->add_lost_lease_ids(lease), reported_lost_.insert(lease);
    }
    cv_.notify_all();
    return grpc::Status::OK;
  }
  grpc::Status FetchArtifact(grpc::ServerContext*, const v1::DownloadArtifactRequest* request,
                             grpc::ServerWriter<v1::ArtifactChunk>* writer) override {
    {
      std::lock_guard lock(mu_);
      ++fetches_;
    }
    std::string bytes;
    {
      // Given artifacts, or checkpoints uploaded earlier (a resumed job fetches one).
      std::lock_guard lock(mu_);
      auto it = artifacts_.find(request->artifact_id());
      auto up = uploaded_bytes_.find(request->artifact_id());
      if (it != artifacts_.end()) bytes = it->second;
      else if (up != uploaded_bytes_.end()) bytes = up->second;
      else return {grpc::StatusCode::NOT_FOUND, "no such artifact"};
    }
    if (request->offset() > bytes.size()) return {grpc::StatusCode::OUT_OF_RANGE, "offset past the end"};
    constexpr std::size_t kChunk = 4096;  // several chunks for the worker to reassemble
    {
      std::lock_guard lock(mu_);
      if (request->offset() == 0) ++downloads_[request->artifact_id()];
    }
    // Like rig-server: at least one message (the description), even at offset = size.
    for (std::size_t at = request->offset(); at < bytes.size() || at == request->offset(); at += kChunk) {
      v1::ArtifactChunk chunk;
      if (at == request->offset()) {
        chunk.mutable_artifact()->set_id(request->artifact_id());
        chunk.mutable_artifact()->set_name(request->artifact_id() + ".bin");
        chunk.mutable_artifact()->set_bytes(bytes.size());
        chunk.mutable_artifact()->set_sha256(io::sha256_hex(bytes));
      }
      chunk.set_offset(at);
      chunk.set_data(bytes.substr(at, kChunk));
      if (!writer->Write(chunk)) return {grpc::StatusCode::CANCELLED, "client went away"};
    }
    return grpc::Status::OK;
  }

  grpc::Status ReportJobEvents(grpc::ServerContext*, const v1::ReportJobEventsRequest* request,
                               v1::ReportJobEventsResponse*) override {
    std::lock_guard lock(mu_);
    reports_.push_back(*request);
    return grpc::Status::OK;
  }
  grpc::Status UploadJobArtifact(grpc::ServerContext*, grpc::ServerReader<v1::UploadJobArtifactRequest>* reader,
                                 v1::UploadJobArtifactResponse* response) override {
    v1::UploadJobArtifactRequest message;
    if (!reader->Read(&message) || !message.has_header()) return {grpc::StatusCode::INVALID_ARGUMENT, "no header"};
    const v1::JobArtifactHeader header = message.header();
    std::string bytes;
    while (reader->Read(&message)) bytes += message.chunk();
    if (bytes.size() != header.total_bytes() || io::sha256_hex(bytes) != header.sha256())
      return {grpc::StatusCode::DATA_LOSS, "size or sha256 mismatch"};
    std::lock_guard lock(mu_);
    // Fenced like rig-server: once a lease is lost, its uploads change nothing.
    if (reported_lost_.contains(header.lease_id())) return {grpc::StatusCode::ABORTED, "lease lost"};
    uploads_.push_back(header);
    response->mutable_artifact()->set_id("ck-" + std::to_string(uploads_.size()));
    response->mutable_artifact()->set_kind(header.kind());
    response->mutable_artifact()->set_bytes(bytes.size());
    uploaded_bytes_[response->artifact().id()] = bytes;
    return grpc::Status::OK;
  }
  grpc::Status FinishJob(grpc::ServerContext*, const v1::FinishJobRequest* request, v1::FinishJobResponse*) override {
    std::lock_guard lock(mu_);
    finished_.push_back(*request);
    cv_.notify_all();
    return grpc::Status::OK;
  }

  bool wait_finished(std::size_t n, std::chrono::seconds timeout) {
    std::unique_lock lock(mu_);
    return cv_.wait_for(lock, timeout, [&] { return finished_.size() >= n; });
  }
  bool wait_completed(std::chrono::seconds timeout) {
    std::unique_lock lock(mu_);
    return cv_.wait_for(lock, timeout, [&] { return !completed_.empty(); });
  }
  bool wait_heartbeat(std::chrono::seconds timeout) {
    std::unique_lock lock(mu_);
    return cv_.wait_for(lock, timeout, [&] { return heartbeats_ > 0; });
  }

  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<v1::PullWorkResponse> work_;
  std::map<std::string, std::string> artifacts_;
  std::set<std::string> cancel_, lost_, heartbeat_leases_;
  std::set<std::string> reported_lost_;  // lost_ leases a heartbeat has reported
  int pulls_ = 0, pulls_refusing_jobs_ = 0, heartbeats_ = 0, fetches_ = 0;
  v1::RegisterRequest registration_;
  std::vector<v1::CompletePredictRequest> completed_;
  std::vector<v1::ReportJobEventsRequest> reports_;
  std::vector<v1::JobArtifactHeader> uploads_;
  std::map<std::string, std::string> uploaded_bytes_;
  std::map<std::string, int> downloads_;
  std::vector<v1::FinishJobRequest> finished_;
};

pid_t spawn(const std::vector<std::string>& args, const std::string& log) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return rc == 0 ? pid : -1;
}

// The exit status, or -1 after the timeout.
int wait_exit(pid_t pid, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(50ms);
  }
  return -1;
}

std::unique_ptr<grpc::Server> start_server(FakeWorkerService& service, int* port) {
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), port);
  builder.SetMaxReceiveMessageSize(64 << 20);
  builder.RegisterService(&service);
  return builder.BuildAndStart();
}

pid_t spawn_pool(int port, const fs::path& dir, const std::string& log, const std::string& cache = "cache") {
  return spawn({AUTORIG_MPIEXEC, "-np", "2", "--oversubscribe", "--allow-run-as-root", AUTORIG_RIG_WORKER, "--server",
                "127.0.0.1:" + std::to_string(port), "--models-dir", (dir / "models").string(), "--cache-dir",
                (dir / cache).string(), "--default-data", (dir / "empty").string(), "--threads-per-rank", "1",
                "--pull-wait-ms", "300"},
               log);
}

// Rank 0's pid from its start line ("rank=0 event=worker_start pid=N").
pid_t rank0_pid(const std::string& log) {
  const std::string text = read_all(log), key = "rank=0 event=worker_start pid=";
  const auto at = text.find(key);
  return at == std::string::npos ? -1 : static_cast<pid_t>(std::atol(text.c_str() + at + key.size()));
}

TEST(RigWorkerMpi, PredictBatchOfThreeSplitOverTwoRanksComesBackComplete) {
  const fs::path dir = fs::temp_directory_path() / ("rig-worker-mpi-test-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "models");
  testing::write_checkpoint((dir / "models" / "ptcnn-skeleton.ckpt").string(), testing::tiny_model("ptcnn-skeleton"));
  testing::write_checkpoint((dir / "skin.ckpt").string(), testing::tiny_model("ptcnn-skin"));

  // Three meshes of different sizes; the second asks for a GLB, the third brings joints.
  const std::vector<mesh::RiggedAsset> meshes = {testing::ellipsoid_mesh(20, 24, 1.8f),
                                                 testing::ellipsoid_mesh(30, 30, 170.0f, 5.0f),
                                                 testing::ellipsoid_mesh(24, 20, 1.0f)};
  v1::PredictBatch batch;
  batch.set_batch_id("batch-1");
  batch.set_skeleton_model_id("builtin:ptcnn-skeleton");
  batch.set_skin_model_id("job-1:ptcnn-skin");
  batch.set_skin_artifact_id("art-skin");
  std::vector<float> given_joints(66);
  for (std::size_t i = 0; i < given_joints.size(); ++i) given_joints[i] = 0.01f * static_cast<float>(i % 7) + (i % 3 == 1 ? 0.5f : 0.0f);
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    v1::PredictItem* item = batch.add_items();
    item->set_request_id("req-" + std::to_string(i));
    *item->mutable_mesh() = testing::to_arrays(meshes[i]);
    item->mutable_options()->set_seed(i);
    if (i == 1) {
      item->mutable_options()->set_return_glb(true);
      item->mutable_options()->set_naming(v1::JOINT_NAMING_MIXAMO);
    }
    if (i == 2) {
      item->mutable_joints()->Add(given_joints.begin(), given_joints.end());
      item->mutable_options()->set_skin_top_k(8);
    }
  }

  std::deque<v1::PullWorkResponse> work(1);
  *work[0].mutable_predict() = batch;
  FakeWorkerService service(std::move(work), {{"art-skin", read_all((dir / "skin.ckpt").string())}});
  int port = 0;
  std::unique_ptr<grpc::Server> server = start_server(service, &port);
  ASSERT_GT(port, 0);

  const std::string log = (dir / "worker.log").string();
  const pid_t pid = spawn_pool(port, dir, log);
  ASSERT_GT(pid, 0);
  const bool completed = service.wait_completed(120s);
  const bool heartbeat = service.wait_heartbeat(10s);  // every 200 ms
  // Stop the pool either way, then look at what came back.  SIGTERM goes to rank 0 (mpirun
  // itself exits 1 after forwarding a signal, however cleanly the ranks stop): rank 0
  // broadcasts the stop, every rank finalizes, and mpirun exits 0.
  const pid_t rank0 = rank0_pid(log);
  kill(rank0 > 0 ? rank0 : pid, SIGTERM);
  const int exit_code = wait_exit(pid, 60s);
  if (exit_code == -1) kill(pid, SIGKILL), waitpid(pid, nullptr, 0);
  server->Shutdown();
  const std::string worker_log = read_all(log);
  ASSERT_TRUE(completed) << worker_log;
  EXPECT_EQ(exit_code, 0) << worker_log;

  std::lock_guard lock(service.mu_);
  EXPECT_EQ(service.registration_.ranks(), 2u);
  EXPECT_EQ(service.registration_.threads_per_rank(), 1u);
  EXPECT_EQ(service.fetches_, 1) << "the skin artifact is fetched once";
  EXPECT_EQ(service.downloads_["art-skin"], 1);
  ASSERT_EQ(service.completed_.size(), 1u);
  const v1::CompletePredictRequest& done = service.completed_[0];
  EXPECT_EQ(done.worker_id(), "w-test");
  EXPECT_EQ(done.batch_id(), "batch-1");
  EXPECT_GT(done.compute_seconds(), 0);
  ASSERT_EQ(done.results_size(), 3);
  for (int i = 0; i < 3; ++i) {
    const v1::PredictItemResult& r = done.results(i);
    SCOPED_TRACE(r.request_id());
    EXPECT_EQ(r.request_id(), "req-" + std::to_string(i));
    ASSERT_EQ(r.error_code(), 0) << r.error_message();
    const v1::PredictResponse& p = r.response();
    ASSERT_EQ(p.joints_size(), 66);
    ASSERT_EQ(p.parents_size(), 22);
    ASSERT_EQ(p.joint_names_size(), 22);
    for (int j = 0; j < 22; ++j) EXPECT_EQ(p.parents(j), rig::kParents[static_cast<std::size_t>(j)]);
    const auto V = static_cast<std::uint32_t>(meshes[static_cast<std::size_t>(i)].vertex_count());
    EXPECT_EQ(p.skin().vertex_count(), V);
    EXPECT_EQ(p.skin().k(), i == 2 ? 8u : 4u);
    EXPECT_EQ(static_cast<std::uint32_t>(p.skin().weights_size()), V * p.skin().k());
    for (std::uint32_t v = 0; v < V; ++v) {
      float sum = 0;
      for (std::uint32_t s = 0; s < p.skin().k(); ++s) sum += p.skin().weights(static_cast<int>(v * p.skin().k() + s));
      ASSERT_NEAR(sum, 1.0f, 1e-5f) << "vertex " << v;
    }
    EXPECT_EQ(p.model().skin_model_id(), "job-1:ptcnn-skin");
    EXPECT_EQ(p.model().skeleton_model_id(), i == 2 ? "" : "builtin:ptcnn-skeleton");
    EXPECT_EQ(p.batch_size(), 3u);
    EXPECT_GT(p.timings().compute_seconds(), 0);
    // Joints in the mesh's units: inside (a margin around) the mesh's bounding box.
    const mesh::RiggedAsset& m = meshes[static_cast<std::size_t>(i)];
    const Eigen::Vector3f lo = m.vertices.rowwise().minCoeff(), hi = m.vertices.rowwise().maxCoeff();
    const float margin = (hi - lo).maxCoeff();
    for (int j = 0; j < 66; ++j)
      EXPECT_TRUE(p.joints(j) >= lo(j % 3) - margin && p.joints(j) <= hi(j % 3) + margin) << j << " " << p.joints(j);
  }
  EXPECT_EQ(done.results(0).response().joint_names(1), "spine");
  EXPECT_EQ(done.results(1).response().joint_names(0), "mixamorig:Hips");
  for (int j = 0; j < 66; ++j) EXPECT_EQ(done.results(2).response().joints(j), given_joints[static_cast<std::size_t>(j)]);
  EXPECT_TRUE(done.results(0).response().glb().empty());
  const std::string& glb = done.results(1).response().glb();
  ASSERT_FALSE(glb.empty());
  absl::StatusOr<mesh::RiggedAsset> back = mesh::import_asset_bytes(glb, "glb");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->bones.size(), 22u);
  EXPECT_EQ(back->vertex_count(), meshes[1].vertex_count());

  // Both ranks computed: shares of 2 and 1 items (contiguous, rank order).
  EXPECT_NE(worker_log.find("event=share_rigged rank=0 batch=batch-1 items=2 first=0"), std::string::npos) << worker_log;
  EXPECT_NE(worker_log.find("event=share_rigged rank=1 batch=batch-1 items=1 first=2"), std::string::npos) << worker_log;
  EXPECT_NE(worker_log.find("event=stop rank=1"), std::string::npos) << worker_log;
  EXPECT_TRUE(heartbeat);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace autorig::worker

namespace autorig::worker {
namespace {

v1::PullWorkResponse train_lease(const std::string& job, const std::string& lease, const std::string& dataset,
                                 nlohmann::json config) {
  v1::PullWorkResponse work;
  v1::JobLease* l = work.mutable_lease();
  l->set_lease_id(lease);
  l->mutable_job()->set_id(job);
  l->mutable_job()->set_kind(v1::JOB_KIND_TRAIN);
  l->mutable_job()->set_attempt(1);
  v1::TrainJobSpec* spec = l->mutable_job()->mutable_spec()->mutable_train();
  spec->set_model("ptcnn-skeleton");
  spec->set_dataset_id(dataset);
  spec->set_config_json(config.dump());
  return work;
}

// Two leases: job-1 trains to the end on a fetched dataset (a zip: fetched by rank 0 and
// broadcast to rank 1, which has its own cache dir as on another host) and synthetic characters, streams metrics, uploads checkpoints and
// finishes SUCCEEDED with its best checkpoint; job-2 (the default data directory) is
// cancelled through a heartbeat and finishes CANCELLED after its next step; job-1's second
// attempt resumes from a checkpoint of the first and trains only what was left; job-4's
// lease is lost (heartbeat) and the pool drops it silently.
TEST(RigWorkerMpi, TrainJobsSucceedCancelResumeAndLoseTheirLease) {
  const fs::path dir = fs::temp_directory_path() / ("rig-worker-train-test-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "empty");
  nlohmann::json config = train::to_json(autorig::testing::tiny_config());
  config.erase("model");  // the spec's model, at the tiny widths below
  config["model"] = autorig::testing::tiny_config().model;
  config["tensorboard"] = false;
  nlohmann::json long_config = config;
  long_config["epochs"] = 500;
  io::NpzWriter zip;
  ASSERT_TRUE(zip.add_encoded("notes/readme", "not a character").ok());
  std::deque<v1::PullWorkResponse> work;
  work.push_back(train_lease("job-1", "lease-1", "ds-1", config));
  work.push_back(train_lease("job-2", "lease-2", "", long_config));
  // job-4: its lease is reported lost by a heartbeat: it stops and sends nothing more.
  work.push_back(train_lease("job-4", "lease-4", "", long_config));
  // job-1 again, as a second attempt resuming from its epoch-0 "last" checkpoint (uploads
  // of epoch 0: best = ck-1, last = ck-2): it trains epoch 1 only.
  work.push_back(train_lease("job-1", "lease-3", "ds-1", config));
  work.back().mutable_lease()->set_resume_checkpoint_artifact_id("ck-2");
  FakeWorkerService service(std::move(work), {{"ds-1", *zip.finish()}});
  service.cancel_.insert("lease-2");
  service.lost_.insert("lease-4");
  int port = 0;
  std::unique_ptr<grpc::Server> server = start_server(service, &port);
  ASSERT_GT(port, 0);
  const std::string log = (dir / "worker.log").string();
  const pid_t pid = spawn_pool(port, dir, log, "cache-{rank}");
  ASSERT_GT(pid, 0);
  const bool finished = service.wait_finished(3, 240s);
  const pid_t rank0 = rank0_pid(log);
  kill(rank0 > 0 ? rank0 : pid, SIGTERM);
  const int exit_code = wait_exit(pid, 60s);
  if (exit_code == -1) kill(pid, SIGKILL), waitpid(pid, nullptr, 0);
  server->Shutdown();
  const std::string worker_log = read_all(log);
  ASSERT_TRUE(finished) << worker_log;
  EXPECT_EQ(exit_code, 0) << worker_log;

  std::lock_guard lock(service.mu_);
  ASSERT_EQ(service.finished_.size(), 3u);
  const v1::FinishJobRequest& done = service.finished_[0];
  EXPECT_EQ(done.lease_id(), "lease-1");
  EXPECT_EQ(done.state(), v1::JOB_STATE_SUCCEEDED) << done.error() << "\n" << worker_log;
  EXPECT_EQ(done.model_name(), "ptcnn-skeleton");
  EXPECT_TRUE(done.metrics().contains("j2j"));
  ASSERT_EQ(done.artifact_ids_size(), 2) << "the best and the last checkpoint";
  EXPECT_EQ(done.artifact_ids(0), done.model_artifact_id());
  // The model artifact is an uploaded best checkpoint of lease 1, and it loads.
  int best = -1;
  for (std::size_t i = 0; i < service.uploads_.size(); ++i)
    if ("ck-" + std::to_string(i + 1) == done.model_artifact_id()) best = static_cast<int>(i);
  ASSERT_GE(best, 0) << done.model_artifact_id();
  EXPECT_EQ(service.uploads_[static_cast<std::size_t>(best)].lease_id(), "lease-1");
  EXPECT_TRUE(service.uploads_[static_cast<std::size_t>(best)].best());
  EXPECT_EQ(service.uploads_[static_cast<std::size_t>(best)].kind(), "checkpoint");
  const fs::path ckpt = dir / "model.ckpt";
  std::ofstream(ckpt, std::ios::binary) << service.uploaded_bytes_[done.model_artifact_id()];
  absl::StatusOr<nn::CheckpointData> loaded = nn::load_checkpoint(ckpt.string());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->model_config["model"], "ptcnn-skeleton");

  // Metrics: steps with progress, epochs with validation.
  int steps = 0, epochs = 0, validations = 0;
  for (const v1::ReportJobEventsRequest& r : service.reports_) {
    if (r.lease_id() != "lease-1") continue;
    for (const v1::JobEvent& e : r.events()) {
      steps += e.metrics().scope() == "step";
      epochs += e.metrics().scope() == "epoch";
      validations += e.metrics().scope() == "validation";
    }
  }
  EXPECT_EQ(steps, 6) << "6 synthetic characters, batch 2, 2 epochs";
  EXPECT_EQ(epochs, 2);
  EXPECT_EQ(validations, 2);

  const v1::FinishJobRequest& cancelled = service.finished_[1];
  EXPECT_EQ(cancelled.lease_id(), "lease-2");
  EXPECT_EQ(cancelled.state(), v1::JOB_STATE_CANCELLED) << cancelled.error();
  EXPECT_TRUE(service.heartbeat_leases_.contains("lease-2"));
  // It stopped long before its 500 epochs.
  ASSERT_FALSE(service.uploads_.empty());
  int lease2_last = -1;
  for (std::size_t i = 0; i < service.uploads_.size(); ++i)
    if (service.uploads_[i].lease_id() == "lease-2") lease2_last = static_cast<int>(i);
  ASSERT_GE(lease2_last, 0);
  EXPECT_LT(service.uploads_[static_cast<std::size_t>(lease2_last)].epoch(), 500);

  // The resumed attempt: epoch 1 only (steps 4–6), then SUCCEEDED.
  EXPECT_EQ(service.uploads_[1].name(), "ptcnn-skeleton-last-e1-s3.ckpt") << "ck-2 is job-1's epoch-0 state";
  const v1::FinishJobRequest& resumed = service.finished_[2];
  EXPECT_EQ(resumed.lease_id(), "lease-3");
  EXPECT_EQ(resumed.state(), v1::JOB_STATE_SUCCEEDED) << resumed.error();
  std::vector<std::int64_t> resumed_steps;
  for (const v1::ReportJobEventsRequest& r : service.reports_)
    if (r.lease_id() == "lease-3")
      for (const v1::JobEvent& e : r.events())
        if (e.metrics().scope() == "step") resumed_steps.push_back(e.metrics().step());
  EXPECT_EQ(resumed_steps, (std::vector<std::int64_t>{4, 5, 6}));
  // The dataset was downloaded once: the second attempt found it in rank 0's cache, still
  // described by the server with the same sha256.
  EXPECT_EQ(service.downloads_["ds-1"], 1);

  // The lost lease: reported by a heartbeat, then no FinishJob (the three above are leases
  // 1, 2, 3); checkpoints written before the report may have been accepted, later ones are
  // fenced by the service.
  EXPECT_TRUE(service.reported_lost_.contains("lease-4"));
  for (const v1::FinishJobRequest& f : service.finished_) EXPECT_NE(f.lease_id(), "lease-4");
  EXPECT_NE(worker_log.find("event=job_abandoned job=job-4 lease=lease-4 reason=lease_lost"), std::string::npos)
      << worker_log;
  EXPECT_NE(worker_log.find("event=artifact_cached artifact=ds-1"), std::string::npos) << worker_log;
  EXPECT_NE(worker_log.find("event=training_started rank=1 job=job-1"), std::string::npos) << worker_log;
  // Rank 1 staged the dataset from rank 0's broadcast into its own cache.
  EXPECT_NE(worker_log.find("rank=1 event=dataset_staged"), std::string::npos) << worker_log;
  EXPECT_TRUE(fs::exists(dir / "cache-1" / "datasets")) << worker_log;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace autorig::worker

namespace autorig::worker {
namespace {

v1::PullWorkResponse one_item_batch(const std::string& id) {
  v1::PullWorkResponse work;
  v1::PredictBatch* batch = work.mutable_predict();
  batch->set_batch_id(id);
  batch->set_skeleton_model_id("builtin:ptcnn-skeleton");
  batch->set_skin_model_id("builtin:ptcnn-skin");
  v1::PredictItem* item = batch->add_items();
  item->set_request_id(id + "-r");
  *item->mutable_mesh() = testing::to_arrays(testing::ellipsoid_mesh(16, 16, 1.0f));
  return work;
}

// The pool starts before the server exists (Register is retried with backoff), serves a
// batch, survives the server going away and coming back on the same port (PullWork
// retried), and serves the next batch from the new server.
TEST(RigWorkerMpi, ReconnectsWhenTheServerComesAndGoes) {
  const fs::path dir = fs::temp_directory_path() / ("rig-worker-reconnect-test-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "models");
  fs::create_directories(dir / "empty");
  testing::write_checkpoint((dir / "models" / "ptcnn-skeleton.ckpt").string(), testing::tiny_model("ptcnn-skeleton"));
  testing::write_checkpoint((dir / "models" / "ptcnn-skin.ckpt").string(), testing::tiny_model("ptcnn-skin"));
  // A free port: bound once by a server that is shut down at once.
  int port = 0;
  {
    FakeWorkerService probe({}, {});
    std::unique_ptr<grpc::Server> s = start_server(probe, &port);
    s->Shutdown();
  }
  ASSERT_GT(port, 0);
  const std::string log = (dir / "worker.log").string();
  const pid_t pid = spawn_pool(port, dir, log);
  ASSERT_GT(pid, 0);
  std::this_thread::sleep_for(1500ms);  // Register fails and is retried meanwhile

  const auto serve_one = [&](const std::string& batch_id) {
    std::deque<v1::PullWorkResponse> work;
    work.push_back(one_item_batch(batch_id));
    FakeWorkerService service(std::move(work), {});
    int bound = 0;
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:" + std::to_string(port), grpc::InsecureServerCredentials(), &bound);
    builder.RegisterService(&service);
    std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
    EXPECT_EQ(bound, port);
    const bool completed = service.wait_completed(60s);
    server->Shutdown(std::chrono::system_clock::now() + 1s);
    std::lock_guard lock(service.mu_);
    if (!completed || service.completed_.empty()) return std::string("nothing");
    const auto& r = service.completed_[0];
    return r.batch_id() + ":" + std::to_string(r.results_size()) + ":" + std::to_string(r.results(0).error_code());
  };
  const std::string first = serve_one("b-first");
  std::this_thread::sleep_for(1000ms);  // no server: PullWork fails and is retried
  const std::string second = serve_one("b-second");

  const pid_t rank0 = rank0_pid(log);
  kill(rank0 > 0 ? rank0 : pid, SIGTERM);
  const int exit_code = wait_exit(pid, 60s);
  if (exit_code == -1) kill(pid, SIGKILL), waitpid(pid, nullptr, 0);
  const std::string worker_log = read_all(log);
  EXPECT_EQ(first, "b-first:1:0") << worker_log;
  EXPECT_EQ(second, "b-second:1:0") << worker_log;
  EXPECT_EQ(exit_code, 0) << worker_log;
  EXPECT_NE(worker_log.find("event=call_retry call=Register"), std::string::npos) << worker_log;
  EXPECT_NE(worker_log.find("event=pull_failed"), std::string::npos) << worker_log;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace autorig::worker
