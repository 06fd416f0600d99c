// rig-worker pieces that need neither MPI nor a server (label unit): batch shares, the
// command encoding, PredictResponse building, the model resolver and rigger cache (fake
// fetcher), the predict runner on one process, the observer → events mapping, the trainer
// JSON of a job spec, dataset unpacking, options.
#include "tests/worker/worker_test_support.h"

#include "core/io/npz_writer.h"
#include "core/mesh/import.h"
#include "core/rig/skeleton.h"
#include "worker/batch_shares.h"
#include "worker/command.h"
#include "worker/complete_split.h"
#include "worker/job_observer.h"
#include "worker/lease_monitor.h"
#include "worker/model_cache.h"
#include "worker/predict_response.h"
#include "worker/predict_runner.h"
#include "worker/server_link.h"
#include "worker/train_job.h"
#include "worker/train_runner.h"
#include "worker/worker_options.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace autorig::worker {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

using testing::FakeFlags;
using testing::read_all;

class TempDir {
 public:
  TempDir() {
    static int n = 0;
    path_ = fs::temp_directory_path() / ("worker-unit-" + std::to_string(::getpid()) + "-" + std::to_string(n++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// ---------------------------------------------------------------------------------------
// Shares

TEST(BatchShares, ContiguousCoveringAndBalanced) {
  for (std::size_t count = 0; count <= 11; ++count) {
    for (int ranks = 1; ranks <= 4; ++ranks) {
      std::size_t next = 0;
      for (int r = 0; r < ranks; ++r) {
        const Share s = share_of(count, ranks, r);
        EXPECT_EQ(s.begin, next) << count << " items, rank " << r << " of " << ranks;
        EXPECT_GE(s.size(), count / static_cast<std::size_t>(ranks));
        EXPECT_LE(s.size(), count / static_cast<std::size_t>(ranks) + 1);
        // Larger shares come first.
        if (r > 0) {
          EXPECT_LE(s.size(), share_of(count, ranks, r - 1).size());
        }
        next = s.end;
      }
      EXPECT_EQ(next, count);
    }
  }
  EXPECT_EQ(share_of(3, 2, 0).size(), 2u);
  EXPECT_EQ(share_of(3, 2, 1).begin, 2u);
  EXPECT_EQ(share_of(1, 4, 3).size(), 0u);
}

// ---------------------------------------------------------------------------------------
// Commands

TEST(Command, RoundTripsEveryKindWithBinaryPayload) {
  for (CommandKind kind : {CommandKind::kStop, CommandKind::kLoadModels, CommandKind::kPredict, CommandKind::kTrain}) {
    const std::string payload = kind == CommandKind::kStop ? "" : std::string("a\0b\xff", 4);
    absl::StatusOr<Command> back = decode_command(encode_command({kind, payload}));
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->kind, kind);
    EXPECT_EQ(back->payload, payload);
  }
  EXPECT_EQ(command_name(CommandKind::kPredict), "predict");
}

TEST(Command, RejectsEmptyAndUnknownKinds) {
  EXPECT_EQ(decode_command("").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(decode_command(std::string(1, '\0')).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(decode_command("\x09rest").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(Command, LengthPrefixedBytesDetectTruncation) {
  std::string out;
  put_bytes(out, "hello");
  put_bytes(out, "");
  std::size_t at = 0;
  EXPECT_EQ(*get_bytes(out, &at), "hello");
  EXPECT_EQ(*get_bytes(out, &at), "");
  EXPECT_EQ(at, out.size());
  std::size_t again = 0;
  EXPECT_EQ(get_bytes(std::string_view(out).substr(0, 10), &again).status().code(), absl::StatusCode::kOutOfRange);
  again = 0;
  EXPECT_EQ(get_bytes(std::string_view(out).substr(0, 5), &again).status().code(), absl::StatusCode::kOutOfRange);
}

TEST(ModelBlobs, RoundTripAndStrictness) {
  ModelBlobs blobs;
  blobs.skeleton = {"builtin:ptcnn-skeleton", "", "ptcnn-skeleton"};
  blobs.skin = {"artifact:a1", std::string("CK\0PT", 5), ""};
  const std::string bytes = encode_model_blobs(blobs);
  absl::StatusOr<ModelBlobs> back = decode_model_blobs(bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->skeleton.key, "builtin:ptcnn-skeleton");
  EXPECT_EQ(back->skeleton.untrained, "ptcnn-skeleton");
  EXPECT_EQ(back->skin.checkpoint, std::string("CK\0PT", 5));
  EXPECT_EQ(rigger_key(*back), rigger_key(blobs));
  EXPECT_FALSE(decode_model_blobs(bytes + "x").ok());
  EXPECT_FALSE(decode_model_blobs(bytes.substr(0, bytes.size() - 1)).ok());
}

TEST(ModelBlobs, BatchKeyMatchesResolvedKey) {
  v1::PredictBatch batch;
  batch.set_skeleton_model_id("builtin:ptcnn-skeleton");
  batch.set_skin_model_id("job-3:ptcnn-skin");
  batch.set_skin_artifact_id("art-9");
  ModelBlobs blobs;
  blobs.skeleton.key = "builtin:ptcnn-skeleton";
  blobs.skin.key = "artifact:art-9";
  EXPECT_EQ(rigger_key(batch), rigger_key(blobs));
}

// ---------------------------------------------------------------------------------------
// PredictResponse

predict::RigResult fake_result(Eigen::Index V) {
  predict::RigResult r;
  for (int j = 0; j < rig::kNumJoints; ++j) r.rig.joints.col(j) = Eigen::Vector3f(j, 10 * j, 100 * j);
  r.rig.skin = Eigen::MatrixXf::Zero(rig::kNumJoints, V);
  for (Eigen::Index v = 0; v < V; ++v) {
    // Vertex v: joint v mod 22 strongest (0.5), then three more.
    for (int i = 0; i < 4; ++i) r.rig.skin(static_cast<int>((v + i) % rig::kNumJoints), v) = 0.5f - 0.1f * i;
    r.rig.skin(static_cast<int>((v + 4) % rig::kNumJoints), v) = 0.1f;
  }
  r.timings.prepare_seconds = 0.25;
  r.timings.network_seconds = 1.0;
  r.timings.transfer_seconds = 0.125;
  return r;
}

v1::PredictItem item_of(const mesh::RiggedAsset& m, const std::string& id) {
  v1::PredictItem item;
  item.set_request_id(id);
  *item.mutable_mesh() = testing::to_arrays(m);
  return item;
}

TEST(PredictResponse, JointsNamesSkinModelAndTimings) {
  const mesh::RiggedAsset m = testing::ellipsoid_mesh(4, 6, 2.0f);
  v1::PredictItem item = item_of(m, "r1");
  item.mutable_options()->set_naming(v1::JOINT_NAMING_MIXAMO);
  absl::StatusOr<ItemMesh> mesh = item_mesh(item);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ResponseContext ctx;
  ctx.model.set_skeleton_model_id("builtin:ptcnn-skeleton");
  ctx.model.set_skin_model_id("builtin:ptcnn-skin");
  ctx.batch_size = 5;
  ctx.share_size = 4;
  const predict::RigResult result = fake_result(m.vertex_count());
  absl::StatusOr<v1::PredictResponse> r = build_response(item, *mesh, result, ctx);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->request_id(), "r1");
  ASSERT_EQ(r->joints_size(), 66);
  EXPECT_EQ(r->joints(3 * 7 + 0), 7.0f);  // joint 7: x, y, z interleaved
  EXPECT_EQ(r->joints(3 * 7 + 1), 70.0f);
  EXPECT_EQ(r->joints(3 * 7 + 2), 700.0f);
  ASSERT_EQ(r->parents_size(), 22);
  EXPECT_EQ(r->parents(0), -1);
  EXPECT_EQ(r->parents(9), 8);
  EXPECT_EQ(r->joint_names(0), "mixamorig:Hips");
  EXPECT_EQ(r->skin().vertex_count(), m.vertex_count());
  EXPECT_EQ(r->skin().k(), 4u);
  // Vertex 3: joints 3, 4, 5, 6 (0.5, 0.4, 0.3, 0.2 of 1.5 → renormalized), joint 7 dropped.
  EXPECT_EQ(r->skin().joints(3 * 4 + 0), 3u);
  EXPECT_EQ(r->skin().joints(3 * 4 + 3), 6u);
  EXPECT_NEAR(r->skin().weights(3 * 4 + 0), 0.5f / 1.4f, 1e-6f);
  EXPECT_NEAR(r->skin().weights(3 * 4 + 3), 0.2f / 1.4f, 1e-6f);
  EXPECT_TRUE(r->glb().empty());
  EXPECT_EQ(r->model().skeleton_model_id(), "builtin:ptcnn-skeleton");
  EXPECT_EQ(r->batch_size(), 5u);
  // Own preparation and transfer, a quarter of the shared forward, plus the export.
  EXPECT_GE(r->timings().compute_seconds(), 0.25 + 0.25 + 0.125);
  EXPECT_LT(r->timings().compute_seconds(), 0.25 + 0.25 + 0.125 + 1.0);
}

TEST(PredictResponse, GlbWhenAskedAndCallerJointsClearTheSkeletonModel) {
  const mesh::RiggedAsset m = testing::ellipsoid_mesh(6, 8, 1.0f);
  v1::PredictItem item = item_of(m, "r2");
  item.mutable_options()->set_return_glb(true);
  item.mutable_options()->set_skin_top_k(2);
  item.mutable_joints()->Resize(66, 0.5f);
  absl::StatusOr<ItemMesh> mesh = item_mesh(item);
  ASSERT_TRUE(mesh.ok());
  ASSERT_TRUE(mesh->joints.has_value());
  ResponseContext ctx;
  ctx.model.set_skeleton_model_id("builtin:ptcnn-skeleton");
  absl::StatusOr<v1::PredictResponse> r = build_response(item, *mesh, fake_result(m.vertex_count()), ctx);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->skin().k(), 2u);
  EXPECT_EQ(r->joint_names(7), "leftUpperArm");
  EXPECT_EQ(r->model().skeleton_model_id(), "");
  absl::StatusOr<mesh::RiggedAsset> back = mesh::import_asset_bytes(r->glb(), "glb");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->bones.size(), 22u);
  EXPECT_EQ(back->vertex_count(), m.vertex_count());
}

TEST(PredictResponse, BadOptionsAndNoSkin) {
  const mesh::RiggedAsset m = testing::ellipsoid_mesh(3, 5, 1.0f);
  v1::PredictItem item = item_of(m, "r3");
  absl::StatusOr<ItemMesh> mesh = item_mesh(item);
  ASSERT_TRUE(mesh.ok());
  item.mutable_options()->set_skin_top_k(23);
  EXPECT_EQ(build_response(item, *mesh, fake_result(m.vertex_count()), {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  item.mutable_options()->set_skin_top_k(0);
  item.mutable_options()->set_glb_influences(9);
  EXPECT_EQ(build_response(item, *mesh, fake_result(m.vertex_count()), {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  item.mutable_options()->set_glb_influences(0);
  predict::RigResult no_skin = fake_result(m.vertex_count());
  no_skin.rig.skin.resize(0, 0);
  absl::StatusOr<v1::PredictResponse> r = build_response(item, *mesh, no_skin, {});
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->has_skin());
  ASSERT_EQ(r->warnings_size(), 1);
  item.mutable_options()->set_return_glb(true);
  EXPECT_EQ(build_response(item, *mesh, no_skin, {}).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(ItemMesh, RejectsMalformedArrays) {
  const mesh::RiggedAsset m = testing::ellipsoid_mesh(3, 5, 1.0f);
  const v1::PredictItem good = item_of(m, "x");
  ASSERT_TRUE(item_mesh(good).ok());
  auto expect_bad = [](v1::PredictItem item, const std::string& why) {
    absl::StatusOr<ItemMesh> r = item_mesh(item);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << why;
  };
  v1::PredictItem a = good;
  a.mutable_mesh()->mutable_vertices()->RemoveLast();
  expect_bad(a, "vertices not a multiple of 3");
  v1::PredictItem b = good;
  b.mutable_mesh()->mutable_faces()->RemoveLast();
  expect_bad(b, "faces not a multiple of 3");
  v1::PredictItem c = good;
  c.mutable_mesh()->set_faces(4, static_cast<int>(m.vertex_count()));
  expect_bad(c, "face index out of range");
  v1::PredictItem d = good;
  d.mutable_mesh()->set_vertices(2, std::nanf(""));
  expect_bad(d, "NaN vertex");
  v1::PredictItem e = good;
  e.mutable_joints()->Resize(65, 0.0f);
  expect_bad(e, "65 joint floats");
  v1::PredictItem f = good;
  f.mutable_mesh()->clear_vertices();
  expect_bad(f, "no vertices");
}

// ---------------------------------------------------------------------------------------
// Models: resolver with a fake fetcher, the rigger cache

class FakeFetcher final : public ArtifactFetcher {
 public:
  explicit FakeFetcher(std::map<std::string, std::string> files) : files_(std::move(files)) {}
  absl::StatusOr<std::string> fetch(const std::string& id) override {
    ++calls;
    auto it = files_.find(id);
    if (it == files_.end()) return absl::NotFoundError("no artifact " + id);
    return it->second;
  }
  int calls = 0;

 private:
  std::map<std::string, std::string> files_;
};

TEST(ModelResolver, BuiltinFromModelsDirUntrainedOtherwiseArtifactsThroughTheFetcher) {
  TempDir dir;
  fs::create_directories(dir.path() / "models");
  testing::write_checkpoint((dir.path() / "models" / "ptcnn-skeleton.ckpt").string(),
                            testing::tiny_model("ptcnn-skeleton"));
  testing::write_checkpoint((dir.path() / "skin.ckpt").string(), testing::tiny_model("ptcnn-skin"));
  FakeFetcher fetcher({{"art-skin", (dir.path() / "skin.ckpt").string()}});
  ModelResolver resolver(&fetcher, (dir.path() / "models").string());

  absl::StatusOr<ModelBlob> builtin = resolver.resolve("builtin:ptcnn-skeleton", "", "skeleton");
  ASSERT_TRUE(builtin.ok()) << builtin.status();
  EXPECT_EQ(builtin->checkpoint, read_all(dir.path() / "models" / "ptcnn-skeleton.ckpt"));
  EXPECT_TRUE(builtin->untrained.empty());

  absl::StatusOr<ModelBlob> untrained = resolver.resolve("builtin:pct-baseline-skin", "", "skin");
  ASSERT_TRUE(untrained.ok());
  EXPECT_TRUE(untrained->checkpoint.empty());
  EXPECT_EQ(untrained->untrained, "pct-baseline-skin");

  absl::StatusOr<ModelBlob> artifact = resolver.resolve("job-1:ptcnn-skin", "art-skin", "skin");
  ASSERT_TRUE(artifact.ok());
  EXPECT_EQ(artifact->key, "artifact:art-skin");
  EXPECT_EQ(artifact->checkpoint, read_all(dir.path() / "skin.ckpt"));
  EXPECT_EQ(fetcher.calls, 1);

  EXPECT_EQ(resolver.resolve("builtin:nope", "", "skin").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(resolver.resolve("builtin:ptcnn-skin", "", "skeleton").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(resolver.resolve("job-1:x", "", "skin").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(resolver.resolve("job-1:x", "missing", "skin").status().code(), absl::StatusCode::kNotFound);
  absl::StatusOr<ModelBlob> none = resolver.resolve("", "", "skeleton");
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->present());
}

TEST(RiggerCache, LoadsFindsEvictsAndRejectsBadCheckpoints) {
  TempDir dir;
  testing::write_checkpoint((dir.path() / "skel.ckpt").string(), testing::tiny_model("ptcnn-skeleton"));
  testing::write_checkpoint((dir.path() / "skin.ckpt").string(), testing::tiny_model("ptcnn-skin"));
  RiggerCache cache(nullptr, (dir.path() / "scratch").string(), /*capacity=*/1);
  ModelBlobs a;
  a.skeleton = {"skel-a", read_all(dir.path() / "skel.ckpt"), ""};
  a.skin = {"skin-a", read_all(dir.path() / "skin.ckpt"), ""};
  ASSERT_TRUE(cache.load(a).ok());
  predict::Rigger* rigger = cache.find(rigger_key(a));
  ASSERT_NE(rigger, nullptr);
  ASSERT_NE(rigger->skeleton_model(), nullptr);
  EXPECT_EQ(rigger->skeleton_model()->config().stem, 8);  // the checkpoint's config, not the default

  ModelBlobs bad = a;
  bad.skin = {"skin-bad", "not a checkpoint", ""};
  EXPECT_FALSE(cache.load(bad).ok());
  EXPECT_EQ(cache.find(rigger_key(bad)), nullptr);
  EXPECT_NE(cache.find(rigger_key(a)), nullptr) << "a failed load keeps what was there";

  ModelBlobs wrong_kind = a;
  wrong_kind.skin = a.skeleton;
  wrong_kind.skin.key = "skin-wrong";
  EXPECT_EQ(cache.load(wrong_kind).code(), absl::StatusCode::kInvalidArgument);

  ModelBlobs b;
  b.skeleton = a.skeleton;
  b.skin = {"skin-b", read_all(dir.path() / "skin.ckpt"), ""};
  ASSERT_TRUE(cache.load(b).ok());
  EXPECT_EQ(cache.size(), 1u);
  EXPECT_EQ(cache.find(rigger_key(a)), nullptr) << "capacity 1: a was evicted";
  EXPECT_NE(cache.find(rigger_key(b)), nullptr);
}

// ---------------------------------------------------------------------------------------
// Predict on one process

class PredictOnOneRank : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::write_checkpoint((dir_.path() / "skel.ckpt").string(), testing::tiny_model("ptcnn-skeleton"));
    testing::write_checkpoint((dir_.path() / "skin.ckpt").string(), testing::tiny_model("ptcnn-skin"));
    blobs_.skeleton = {"artifact:s", read_all(dir_.path() / "skel.ckpt"), ""};
    blobs_.skin = {"artifact:k", read_all(dir_.path() / "skin.ckpt"), ""};
    batch_.set_batch_id("b1");
    batch_.set_skeleton_model_id("job:s");
    batch_.set_skeleton_artifact_id("s");
    batch_.set_skin_model_id("job:k");
    batch_.set_skin_artifact_id("k");
    for (int i = 0; i < 3; ++i)
      *batch_.add_items() = item_of(testing::ellipsoid_mesh(12 + i, 16, 1.0f + i), "r" + std::to_string(i));
  }
  TempDir dir_;
  ModelBlobs blobs_;
  v1::PredictBatch batch_;
};

TEST_F(PredictOnOneRank, WholeBatchInOrderAndABadItemGetsItsOwnError) {
  train::SingleProcessCommunicator comm;
  RiggerCache cache(nullptr, (dir_.path() / "scratch").string());
  PredictRunner runner(comm, cache);
  EXPECT_FALSE(runner.has_models(batch_));
  ASSERT_TRUE(runner.load_models(blobs_).ok());
  EXPECT_TRUE(runner.has_models(batch_));
  // Item 1: a face index out of range — caught before the network; item 2: degenerate
  // (all vertices at one point) — the Rigger rejects it, so the share is retried per item.
  batch_.mutable_items(1)->mutable_mesh()->set_faces(0, 1'000'000);
  v1::MeshArrays* flat = batch_.mutable_items(2)->mutable_mesh();
  for (int i = 0; i < flat->vertices_size(); ++i) flat->set_vertices(i, 1.0f);
  std::optional<v1::CompletePredictRequest> done = runner.run(batch_);
  ASSERT_TRUE(done.has_value());
  ASSERT_EQ(done->results_size(), 3);
  EXPECT_EQ(done->batch_id(), "b1");
  EXPECT_EQ(done->results(0).error_code(), 0) << done->results(0).error_message();
  EXPECT_EQ(done->results(0).response().joints_size(), 66);
  EXPECT_EQ(done->results(1).error_code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
  EXPECT_NE(done->results(1).error_message().find("faces"), std::string::npos) << done->results(1).error_message();
  EXPECT_EQ(done->results(2).request_id(), "r2");
  EXPECT_NE(done->results(2).error_code(), 0);
}

TEST_F(PredictOnOneRank, MissingModelsAnswerEveryItemWithTheReason) {
  train::SingleProcessCommunicator comm;
  RiggerCache cache(nullptr, (dir_.path() / "scratch").string());
  PredictRunner runner(comm, cache);
  ModelBlobs bad = blobs_;
  bad.skin.checkpoint = "garbage";
  EXPECT_FALSE(runner.load_models(bad).ok());
  std::optional<v1::CompletePredictRequest> done = runner.run(batch_);
  ASSERT_TRUE(done.has_value());
  ASSERT_EQ(done->results_size(), 3);
  for (const auto& r : done->results()) {
    EXPECT_NE(r.error_code(), 0);
    EXPECT_NE(r.error_message().find("artifact:k"), std::string::npos) << r.error_message();
  }
}

TEST(AgreeOnError, OneRankReportsItsOwnError) {
  train::SingleProcessCommunicator comm;
  EXPECT_EQ(agree_on_error(comm, ""), "");
  EXPECT_EQ(agree_on_error(comm, "disk full"), "disk full");
}

// ---------------------------------------------------------------------------------------
// Observer → events

class FakeSink final : public JobSink {
 public:
  absl::Status report(const v1::ReportJobEventsRequest& request) override {
    reports.push_back(request);
    return next_status;
  }
  absl::StatusOr<v1::Artifact> upload(const v1::JobArtifactHeader& header, const std::string& path) override {
    headers.push_back(header);
    paths.push_back(path);
    if (!next_status.ok()) return next_status;
    v1::Artifact a;
    a.set_id("art-" + std::to_string(headers.size()));
    return a;
  }
  absl::Status next_status;
  std::vector<v1::ReportJobEventsRequest> reports;
  std::vector<v1::JobArtifactHeader> headers;
  std::vector<std::string> paths;
};

TEST(JobObserver, StepsAndEpochsBecomeMetricsEventsAndProgress) {
  FakeSink sink;
  FakeFlags flags;
  StopFlag shutdown;
  JobObserver observer(sink, flags, shutdown, "lease-1", "job-1", "ptcnn-skeleton");
  observer.on_step({0, 3, 1, 30, {{"loss", 0.5}, {"lr", 1e-3}}});
  ASSERT_EQ(sink.reports.size(), 1u);
  const v1::ReportJobEventsRequest& step = sink.reports[0];
  EXPECT_EQ(step.lease_id(), "lease-1");
  ASSERT_EQ(step.events_size(), 1);
  EXPECT_EQ(step.events(0).metrics().scope(), "step");
  EXPECT_EQ(step.events(0).metrics().step(), 1);
  EXPECT_EQ(step.events(0).metrics().values().at("loss"), 0.5);
  EXPECT_EQ(step.progress().steps(), 30);
  EXPECT_EQ(step.progress().epochs(), 3);
  EXPECT_EQ(step.progress().metrics().at("train_loss"), 0.5);
  EXPECT_EQ(step.progress().metrics().at("lr"), 1e-3);

  train::EpochReport epoch;
  epoch.epoch = 0;
  epoch.epochs = 3;
  epoch.step = 10;
  epoch.train = {{"loss", 0.4}};
  epoch.validation = {{"j2j", 0.07}};
  epoch.seconds = 2.5;
  observer.on_epoch(epoch);
  ASSERT_EQ(sink.reports.size(), 2u);
  const v1::ReportJobEventsRequest& e = sink.reports[1];
  ASSERT_EQ(e.events_size(), 2);
  EXPECT_EQ(e.events(0).metrics().scope(), "epoch");
  EXPECT_EQ(e.events(0).metrics().values().at("epoch_seconds"), 2.5);
  EXPECT_EQ(e.events(1).metrics().scope(), "validation");
  EXPECT_EQ(e.events(1).metrics().values().at("j2j"), 0.07);
  EXPECT_EQ(e.progress().epoch(), 1);  // one epoch done
  EXPECT_EQ(e.progress().metrics().at("val_j2j"), 0.07);
  EXPECT_EQ(e.progress().metrics().at("train_loss"), 0.4);
  EXPECT_EQ(e.progress().metrics().at("lr"), 1e-3) << "latest values are kept";

  observer.on_warning("skipped a.glb: no hips");
  ASSERT_EQ(sink.reports.size(), 3u);
  EXPECT_EQ(sink.reports[2].events(0).log(), "skipped a.glb: no hips");
}

TEST(JobObserver, CheckpointsAreUploadedAndTheBestIsRemembered) {
  FakeSink sink;
  FakeFlags flags;
  StopFlag shutdown;
  JobObserver observer(sink, flags, shutdown, "lease-1", "job-1", "ptcnn-skin");
  observer.on_checkpoint({"/w/best.ckpt", 1, 20, true, {{"skin_l1", 0.1}}});
  observer.on_checkpoint({"/w/last.ckpt", 1, 20, false, {{"skin_l1", 0.1}}});
  observer.on_checkpoint({"/w/last.ckpt", 1, 25, false, {}});
  ASSERT_EQ(sink.headers.size(), 3u);
  EXPECT_EQ(sink.headers[0].lease_id(), "lease-1");
  EXPECT_EQ(sink.headers[0].kind(), "checkpoint");
  EXPECT_EQ(sink.headers[0].name(), "ptcnn-skin-best-e1-s20.ckpt");
  EXPECT_TRUE(sink.headers[0].best());
  EXPECT_EQ(sink.headers[0].metrics().at("skin_l1"), 0.1);
  EXPECT_EQ(sink.headers[2].step(), 25);
  EXPECT_EQ(sink.paths[1], "/w/last.ckpt");
  EXPECT_EQ(observer.best_artifact_id(), "art-1");
  EXPECT_EQ(observer.last_artifact_id(), "art-3");
  EXPECT_EQ(observer.uploaded().size(), 3u);
}

TEST(JobObserver, AbortedMeansLostAndSilence) {
  FakeSink sink;
  FakeFlags flags;
  StopFlag shutdown;
  JobObserver observer(sink, flags, shutdown, "lease-1", "job-1", "ptcnn-skeleton");
  EXPECT_FALSE(observer.stop_requested());
  sink.next_status = absl::AbortedError("lease lease-1 is not current");
  observer.on_step({0, 1, 1, 10, {{"loss", 1.0}}});
  EXPECT_TRUE(flags.lost());
  EXPECT_TRUE(observer.stop_requested());
  sink.next_status = absl::OkStatus();
  observer.on_step({0, 1, 2, 10, {{"loss", 1.0}}});
  observer.on_checkpoint({"/w/last.ckpt", 0, 2, false, {}});
  EXPECT_EQ(sink.reports.size(), 1u) << "nothing more after the lease is lost";
  EXPECT_TRUE(sink.headers.empty());
}

TEST(JobObserver, CancelAndShutdownStopTheJob) {
  FakeSink sink;
  FakeFlags flags;
  StopFlag shutdown;
  JobObserver observer(sink, flags, shutdown, "l", "j", "m");
  flags.cancel = true;
  EXPECT_TRUE(observer.stop_requested());
  flags.cancel = false;
  EXPECT_FALSE(observer.stop_requested());
  shutdown.request();
  EXPECT_TRUE(observer.stop_requested());
  // A transient failure is not a lost lease.
  sink.next_status = absl::UnavailableError("down");
  observer.on_checkpoint({"/w/last.ckpt", 0, 2, false, {}});
  EXPECT_FALSE(flags.lost());
  EXPECT_EQ(observer.upload_error().code(), absl::StatusCode::kUnavailable);
  EXPECT_TRUE(observer.last_artifact_id().empty());
}

// ---------------------------------------------------------------------------------------
// Train job spec → trainer JSON; dataset unpacking

TEST(TrainConfigJson, TypedFieldsThenConfigJsonThenTheJobsData) {
  v1::TrainJobSpec spec;
  spec.set_model("ptcnn-skin");
  spec.set_epochs(3);
  spec.set_batch_size(4);
  spec.set_learning_rate(5e-4);
  spec.set_seed(9);
  spec.set_checkpoint_every_steps(7);
  spec.set_config_json(R"({"epochs": 2, "data": {"max_files": 5, "paths": ["/etc"]}, "model": {"stem": 8}})");
  absl::StatusOr<json> j = train_config_json(spec, "/data/job");
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ((*j)["mode"], "skin") << "the mode follows the model";
  EXPECT_EQ((*j)["model"]["model"], "ptcnn-skin");
  EXPECT_EQ((*j)["model"]["stem"], 8);
  EXPECT_EQ((*j)["epochs"], 2) << "config_json overrides the typed field";
  EXPECT_EQ((*j)["batch_size"], 4);
  EXPECT_EQ((*j)["seed"], 9);
  EXPECT_EQ((*j)["checkpoint_every_steps"], 7);
  EXPECT_DOUBLE_EQ((*j)["optim"]["lr"].get<double>(), 5e-4);
  EXPECT_EQ((*j)["data"]["max_files"], 5);
  EXPECT_EQ((*j)["data"]["paths"], json::array({"/data/job"})) << "a job reads only its own data";
}

TEST(TrainConfigJson, RejectsBadInput) {
  v1::TrainJobSpec spec;
  spec.set_model("ptcnn-skeleton");
  spec.set_config_json("{not json");
  EXPECT_EQ(train_config_json(spec, "/d").status().code(), absl::StatusCode::kInvalidArgument);
  spec.set_config_json("[1, 2]");
  EXPECT_EQ(train_config_json(spec, "/d").status().code(), absl::StatusCode::kInvalidArgument);
  spec.set_config_json(R"({"no_such_key": 1})");
  absl::StatusOr<json> unknown = train_config_json(spec, "/d");
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(unknown.status().message()).find("no_such_key"), std::string::npos) << unknown.status();
  spec.set_config_json(R"({"data": 3})");
  EXPECT_EQ(train_config_json(spec, "/d").status().code(), absl::StatusCode::kInvalidArgument);
  for (const char* key : {"init_checkpoint", "skeleton_checkpoint"}) {
    spec.set_config_json(std::string(R"({")") + key + R"(": "/etc/shadow"})");
    absl::StatusOr<json> local = train_config_json(spec, "/d");
    EXPECT_EQ(local.status().code(), absl::StatusCode::kInvalidArgument) << key;
    EXPECT_NE(std::string(local.status().message()).find(std::string(key) + " names a file on the worker"),
              std::string::npos)
        << local.status();
  }
  spec.set_config_json("");
  spec.set_model("no-such-model");
  EXPECT_EQ(train_config_json(spec, "/d").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(UnpackDataset, ZipMembersAreWrittenFlatAndCannotEscape) {
  TempDir dir;
  io::NpzWriter zip;
  ASSERT_TRUE(zip.add_encoded("chars/a", "AAA").ok());
  ASSERT_TRUE(zip.add_encoded("more/a", "BBBB").ok());
  // The zip writer refuses names that leave the archive (core/io/zip_writer.h), so the
  // hostile member is written under a same-length stand-in and renamed in the bytes.
  ASSERT_TRUE(zip.add_encoded("xx/xx/escape", "C").ok());
  absl::StatusOr<std::string> bytes = zip.finish();
  ASSERT_TRUE(bytes.ok());
  for (std::size_t at = bytes->find("xx/xx/escape"); at != std::string::npos; at = bytes->find("xx/xx/escape"))
    bytes->replace(at, 5, "../..");
  const fs::path out = dir.path() / "data";
  absl::StatusOr<int> n = unpack_dataset(*bytes, "set.zip", out.string());
  ASSERT_TRUE(n.ok()) << n.status();
  EXPECT_EQ(*n, 3);
  EXPECT_EQ(read_all(out / "a.npy"), "AAA");
  EXPECT_EQ(read_all(out / "a-2.npy"), "BBBB");
  EXPECT_EQ(read_all(out / "escape.npy"), "C");
  EXPECT_FALSE(fs::exists(dir.path() / "escape.npy"));

  UnpackLimits small;
  small.max_total_bytes = 5;
  EXPECT_FALSE(unpack_dataset(*bytes, "set.zip", (dir.path() / "small").string(), small).ok());
  EXPECT_FALSE(unpack_dataset("PK\x03\x04 broken", "set.zip", (dir.path() / "broken").string()).ok());
}

// A member name ends at its first NUL (the file system cuts it there): "a\0x" is "a", so a
// member "a" after it is numbered, not written over it.  Both used to land in "a".
TEST(UnpackDataset, ANameEndsAtItsFirstNul) {
  TempDir dir;
  io::NpzWriter zip;
  ASSERT_TRUE(zip.add_encoded("a.npyQx", "first").ok());  // the writer refuses a NUL: patched below
  ASSERT_TRUE(zip.add_encoded("a", "second").ok());
  ASSERT_TRUE(zip.add_encoded("QQ", "third").ok());  // a name that starts with a NUL: skipped
  absl::StatusOr<std::string> bytes = zip.finish();
  ASSERT_TRUE(bytes.ok());
  auto patch = [&](std::string_view from, const std::string& to) {  // local and central header
    ASSERT_EQ(from.size(), to.size());
    for (std::size_t at = bytes->find(from); at != std::string::npos; at = bytes->find(from))
      bytes->replace(at, from.size(), to);
  };
  patch("a.npyQx.npy", std::string("a.npy\0x.npy", 11));
  patch("QQ.npy", std::string("\0Q.npy", 6));
  const fs::path out = dir.path() / "data";
  absl::StatusOr<int> n = unpack_dataset(*bytes, "set.zip", out.string());
  ASSERT_TRUE(n.ok()) << n.status();
  EXPECT_EQ(*n, 2);
  EXPECT_EQ(read_all(out / "a.npy"), "first");
  EXPECT_EQ(read_all(out / "a-2.npy"), "second");
  int files = 0;
  for (const auto& e : fs::directory_iterator(out)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 2);
}

TEST(UnpackDataset, OneFileAndNpzStayWhole) {
  TempDir dir;
  absl::StatusOr<int> glb = unpack_dataset("glTF....", "hero.glb", (dir.path() / "one").string());
  ASSERT_TRUE(glb.ok());
  EXPECT_EQ(read_all(dir.path() / "one" / "hero.glb"), "glTF....");
  io::NpzWriter npz;
  ASSERT_TRUE(npz.add_encoded("vertices", "V").ok());
  const std::string npz_bytes = *npz.finish();
  ASSERT_TRUE(unpack_dataset(npz_bytes, "char.npz", (dir.path() / "npz").string()).ok());
  EXPECT_EQ(read_all(dir.path() / "npz" / "char.npz"), npz_bytes) << "an .npz is a character, not an archive";
}

// ---------------------------------------------------------------------------------------
// Options

// A batch's answer goes in parts under the server's limit; an answer too large alone is
// RESOURCE_EXHAUSTED with the reason, and the others are still delivered.
TEST(CompleteSplit, PartsUnderTheLimitAndOversizedItemsRefused) {
  v1::CompletePredictRequest all;
  all.set_worker_id("worker-1");
  all.set_batch_id("batch-1");
  all.set_compute_seconds(2.5);
  for (int i = 0; i < 10; ++i) {
    auto* r = all.add_results();
    r->set_request_id("req-" + std::to_string(i));
    r->mutable_response()->set_glb(std::string(i == 7 ? 50'000 : 3'000, 'x'));
  }
  const auto parts = split_complete_predict(all, 10'000);
  ASSERT_GT(parts.size(), 1u);
  int delivered = 0;
  for (std::size_t p = 0; p < parts.size(); ++p) {
    EXPECT_LE(parts[p].ByteSizeLong(), 10'000u) << "part " << p;
    EXPECT_EQ(parts[p].worker_id(), "worker-1");
    EXPECT_EQ(parts[p].batch_id(), "batch-1");
    EXPECT_EQ(parts[p].compute_seconds(), p == 0 ? 2.5 : 0.0);
    for (const auto& r : parts[p].results()) {
      ++delivered;
      if (r.request_id() == "req-7") {
        EXPECT_EQ(r.error_code(), static_cast<int>(grpc::StatusCode::RESOURCE_EXHAUSTED));
        EXPECT_NE(r.error_message().find("more than the server's message limit of 10000"), std::string::npos);
      } else {
        EXPECT_EQ(r.error_code(), 0);
        EXPECT_EQ(r.response().glb().size(), 3'000u);
      }
    }
  }
  EXPECT_EQ(delivered, 10) << "every item answered once";
  EXPECT_EQ(split_complete_predict(all, 1ull << 30).size(), 1u);
}

TEST(ServerLink, ASizeRefusalIsNotRetried) {
  EXPECT_TRUE(is_transient(absl::ResourceExhaustedError("the predict queue is full")));
  EXPECT_FALSE(is_transient(absl::ResourceExhaustedError("Received message larger than max (70000000 vs. 67108864)")));
  EXPECT_TRUE(is_transient(absl::UnavailableError("connection refused")));
  EXPECT_FALSE(is_transient(absl::InvalidArgumentError("bad")));
}

// The progress watchdog: a lease with no progress for the stall timeout is no longer
// renewed and is marked lost; progress (or a new lease) keeps it.
TEST(LeaseMonitor, AStalledLeaseIsGivenUp) {
  LinkOptions link_options;
  link_options.address = "127.0.0.1:1";  // never called: next_request only builds the beat
  auto link = ServerLink::connect(link_options);
  ASSERT_TRUE(link.ok()) << link.status();
  LeaseMonitor monitor(**link, std::chrono::milliseconds(1000), std::chrono::milliseconds(60'000));
  monitor.set_worker_id("worker-1");
  monitor.set_lease("lease-1");
  const auto now = LeaseMonitor::Clock::now();
  EXPECT_EQ(monitor.next_request(now + std::chrono::seconds(59)).lease_ids_size(), 1);
  monitor.note_progress();
  EXPECT_EQ(monitor.next_request(LeaseMonitor::Clock::now() + std::chrono::seconds(59)).lease_ids_size(), 1);
  EXPECT_FALSE(monitor.lost());
  const v1::HeartbeatRequest stalled = monitor.next_request(LeaseMonitor::Clock::now() + std::chrono::seconds(61));
  EXPECT_EQ(stalled.worker_id(), "worker-1") << "the pool still beats";
  EXPECT_EQ(stalled.lease_ids_size(), 0) << "but no longer renews the stalled lease";
  EXPECT_TRUE(monitor.lost());
  monitor.set_lease("lease-2");
  EXPECT_FALSE(monitor.lost());
  EXPECT_EQ(monitor.next_request(LeaseMonitor::Clock::now()).lease_ids(0), "lease-2");
  LeaseMonitor no_watchdog(**link, std::chrono::milliseconds(1000));
  no_watchdog.set_lease("lease-3");
  EXPECT_EQ(no_watchdog.next_request(LeaseMonitor::Clock::now() + std::chrono::hours(48)).lease_ids_size(), 1);
}

TEST(WorkerOptions, DefaultsFlagsAndErrors) {
  absl::StatusOr<WorkerOptions> o = parse_worker_options(
      {"--server", "h:1", "--threads-per-rank", "3", "--pull-wait-ms", "90000", "--cache-dir", "/c"}, "");
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->server, "h:1");
  EXPECT_EQ(o->threads_per_rank, 3);
  EXPECT_EQ(o->pull_wait_ms, 30'000) << "capped at the server's maximum";
  EXPECT_EQ(o->cache_dir, "/c");
  EXPECT_FALSE(parse_worker_options({}, "").ok()) << "--server is required";
  EXPECT_FALSE(parse_worker_options({"--server", "h:1", "--threads-per-rank", "0"}, "").ok());
  EXPECT_FALSE(parse_worker_options({"--server", "h:1", "--bogus", "1"}, "").ok());
  EXPECT_FALSE(parse_worker_options({"--server"}, "").ok());
  EXPECT_TRUE(parse_worker_options({"--help"}, "")->help);
}

TEST(WorkerOptions, CloudsDefaultToTheServedRecipeAndAreBounded) {
  EXPECT_EQ(parse_worker_options({"--server", "h:1"}, "")->clouds, predict::RiggerOptions{}.clouds);
  EXPECT_EQ(parse_worker_options({"--server", "h:1"}, "")->mirror_average, predict::RiggerOptions{}.mirror_average);
  EXPECT_EQ(parse_worker_options({"--server", "h:1", "--clouds", "1"}, "")->clouds, 1);
  EXPECT_FALSE(parse_worker_options({"--server", "h:1", "--clouds", "0"}, "").ok());
  EXPECT_FALSE(parse_worker_options({"--server", "h:1", "--clouds", std::to_string(predict::kMaxClouds + 1)}, "").ok());
}

TEST(WorkerOptions, ThreadsPerRankKeepRanksTimesThreadsWithinCores) {
  EXPECT_EQ(threads_per_rank(0, 2, 2), 1);
  EXPECT_EQ(threads_per_rank(0, 2, 1), 2);
  EXPECT_EQ(threads_per_rank(0, 8, 3), 2);
  EXPECT_EQ(threads_per_rank(0, 2, 4), 1) << "at least one";
  EXPECT_EQ(threads_per_rank(5, 2, 2), 5) << "an explicit value wins";
}

}  // namespace
}  // namespace autorig::worker
