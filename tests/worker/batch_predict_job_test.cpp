// worker/batch_predict_job.h on rank 0 with fakes (label unit): the dataset, the pool's
// compute, the sink, the lease flags and FinishJob are all stand-ins; the archive is read
// back with core/mesh/zip_reader.h.
#include "worker/batch_predict_job.h"

#include "core/io/npy.h"
#include "core/io/zip_writer.h"
#include "core/mesh/zip_reader.h"
#include "core/rig/skeleton.h"
#include "tests/worker/worker_test_support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace autorig::worker {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

using testing::FakeFlags;
using testing::read_all;

// An OBJ of a small ellipsoid (`rings` changes its vertex count).
std::string ellipsoid_obj(int rings) {
  const mesh::RiggedAsset a = testing::ellipsoid_mesh(rings, 8, 1.7f);
  std::ostringstream obj;
  for (Eigen::Index v = 0; v < a.vertices.cols(); ++v)
    obj << "v " << a.vertices(0, v) << " " << a.vertices(1, v) << " " << a.vertices(2, v) << "\n";
  for (Eigen::Index f = 0; f < a.faces.cols(); ++f)
    obj << "f " << a.faces(0, f) + 1 << " " << a.faces(1, f) + 1 << " " << a.faces(2, f) + 1 << "\n";
  return obj.str();
}
std::int64_t ellipsoid_vertices(int rings) { return rings * 8 + 2; }

class FakeSink final : public JobSink {
 public:
  absl::Status report(const v1::ReportJobEventsRequest& request) override {
    reports.push_back(request);
    return absl::OkStatus();
  }
  absl::StatusOr<v1::Artifact> upload(const v1::JobArtifactHeader& header, const std::string& path) override {
    headers.push_back(header);
    uploaded = read_all(path);
    v1::Artifact a;
    a.set_id("art-result");
    a.set_kind(header.kind());
    a.set_bytes(uploaded.size());
    return a;
  }
  std::vector<v1::ReportJobEventsRequest> reports;
  std::vector<v1::JobArtifactHeader> headers;
  std::string uploaded;
};

// The pool: joints from the mesh's bounding box, every vertex bound to the hips; items whose
// request id ends in `fail_suffix` fail as a rigging error would.
v1::CompletePredictRequest fake_compute(const v1::PredictBatch& batch, const std::string& fail_suffix) {
  v1::CompletePredictRequest out;
  out.set_batch_id(batch.batch_id());
  for (const v1::PredictItem& item : batch.items()) {
    v1::PredictItemResult* r = out.add_results();
    r->set_request_id(item.request_id());
    const std::string& id = item.request_id();
    if (!fail_suffix.empty() && id.size() >= fail_suffix.size() &&
        id.compare(id.size() - fail_suffix.size(), fail_suffix.size(), fail_suffix) == 0) {
      r->set_error_code(static_cast<int>(absl::StatusCode::kFailedPrecondition));
      r->set_error_message("the rigger refused this one");
      continue;
    }
    const int V = item.mesh().vertices_size() / 3;
    v1::PredictResponse* response = r->mutable_response();
    response->set_request_id(item.request_id());
    for (int j = 0; j < rig::kNumJoints; ++j)
      for (int c = 0; c < 3; ++c) response->add_joints(item.mesh().vertices(c) + 0.01f * static_cast<float>(j));
    response->mutable_skin()->set_vertex_count(static_cast<std::uint32_t>(V));
    response->mutable_skin()->set_k(1);
    for (int v = 0; v < V; ++v) {
      response->mutable_skin()->add_joints(0);
      response->mutable_skin()->add_weights(1.0f);
    }
    if (item.options().return_glb()) response->set_glb("glTF-fake-" + item.request_id());
    response->mutable_model()->set_skeleton_model_id(batch.skeleton_model_id());
    response->mutable_model()->set_skin_model_id(batch.skin_model_id());
    response->mutable_timings()->set_compute_seconds(0.25);
  }
  return out;
}

class BatchPredictJobTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("batch-job-test-" + std::to_string(::getpid()) + "-" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
    options_.cache_dir = (root_ / "cache").string();
    options_.max_batch_size = 2;
    lease_.set_lease_id("lease-7");
    lease_.mutable_job()->set_id("job-3");
    lease_.mutable_job()->set_attempt(1);
    v1::BatchPredictJobSpec* spec = lease_.mutable_job()->mutable_spec()->mutable_batch_predict();
    spec->set_dataset_id("art-data");
    spec->mutable_options()->set_return_glb(true);
    v1::JobModels* m = lease_.mutable_models();
    m->set_skeleton_model_id("builtin:ptcnn-skeleton");
    m->set_skin_model_id("job-1:ptcnn-skin");
    m->set_skin_artifact_id("art-skin");
    ctx_.fetch = [this](const std::string& id) -> absl::StatusOr<FetchedArtifact> {
      fetched_.push_back(id);
      return FetchedArtifact{dataset_path_.string(), dataset_name_};
    };
    ctx_.sink = &sink_;
    ctx_.lease = &flags_;
    ctx_.shutdown = &shutdown_;
    ctx_.finish = [this](const v1::FinishJobRequest& r) {
      finished_.push_back(r);
      return absl::OkStatus();
    };
    ctx_.compute = [this](const v1::PredictBatch& batch) {
      batches_.push_back(batch);
      if (on_compute_) on_compute_();
      return fake_compute(batch, fail_suffix_);
    };
  }
  void TearDown() override { fs::remove_all(root_); }

  void write_dataset(const std::map<std::string, std::string>& members) {
    io::ZipWriter zip;
    for (const auto& [name, bytes] : members) ASSERT_TRUE(zip.add(name, bytes).ok());
    dataset_path_ = root_ / "dataset.bin";
    dataset_name_ = "meshes.zip";
    ASSERT_TRUE(zip.save(dataset_path_.string()).ok());
  }
  // The uploaded archive's members by name.
  std::map<std::string, std::string> archive() const {
    std::map<std::string, std::string> out;
    absl::StatusOr<mesh::ZipReader> reader = mesh::ZipReader::open(sink_.uploaded, "results.zip");
    EXPECT_TRUE(reader.ok()) << reader.status();
    if (!reader.ok()) return out;
    for (std::size_t i = 0; i < reader->members().size(); ++i)
      out[reader->members()[i].name] = *reader->extract(i, 1 << 26);
    return out;
  }

  fs::path root_, dataset_path_;
  std::string dataset_name_;
  BatchPredictOptions options_;
  v1::JobLease lease_;
  BatchJobContext ctx_;
  FakeSink sink_;
  FakeFlags flags_;
  StopFlag shutdown_;
  std::vector<std::string> fetched_;
  std::vector<v1::FinishJobRequest> finished_;
  std::vector<v1::PredictBatch> batches_;
  std::function<void()> on_compute_;
  std::string fail_suffix_;
};

std::vector<std::int64_t> npy_shape(const std::string& bytes) {
  absl::StatusOr<io::NpyArray> a = io::parse_npy(bytes, "member");
  EXPECT_TRUE(a.ok()) << a.status();
  return a.ok() ? a->shape : std::vector<std::int64_t>{};
}

TEST_F(BatchPredictJobTest, ChunksByMaxBatchSizeAndReportsABadMeshWithoutStoppingTheOthers) {
  write_dataset({{"a0.obj", ellipsoid_obj(3)},
                 {"a1.obj", ellipsoid_obj(4)},
                 {"sub/a2.obj", ellipsoid_obj(5)},
                 {"a3.obj", ellipsoid_obj(6)},
                 {"a4.obj", ellipsoid_obj(7)},
                 {"broken.glb", "glTF\x02\x00\x00\x00 not really a binary glTF"},
                 {"README.txt", "not a mesh"}});
  fail_suffix_ = "/a3.obj";
  run_batch_predict(lease_, options_, ctx_);

  EXPECT_EQ(fetched_, std::vector<std::string>{"art-data"});
  // a0 a1 | a2 a3 | a4 broken: the broken file never reaches the pool.
  ASSERT_EQ(batches_.size(), 3u);
  EXPECT_EQ(batches_[0].items_size(), 2);
  EXPECT_EQ(batches_[1].items_size(), 2);
  EXPECT_EQ(batches_[2].items_size(), 1);
  EXPECT_EQ(batches_[0].batch_id(), "job-3/0");
  EXPECT_EQ(batches_[2].batch_id(), "job-3/2");
  EXPECT_EQ(batches_[0].items(0).request_id(), "job-3/a0.obj");
  EXPECT_EQ(batches_[1].items(0).request_id(), "job-3/a2.obj");
  EXPECT_EQ(batches_[0].skin_artifact_id(), "art-skin");
  EXPECT_EQ(batches_[0].skeleton_model_id(), "builtin:ptcnn-skeleton");
  EXPECT_TRUE(batches_[0].items(0).options().return_glb());

  // One progress report per chunk: meshes done of meshes total.
  ASSERT_EQ(sink_.reports.size(), 3u);
  const std::vector<std::int64_t> done = {2, 4, 6};
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(sink_.reports[i].lease_id(), "lease-7");
    EXPECT_EQ(sink_.reports[i].progress().step(), done[i]);
    EXPECT_EQ(sink_.reports[i].progress().steps(), 6);
    ASSERT_EQ(sink_.reports[i].events_size(), 1);
    EXPECT_EQ(sink_.reports[i].events(0).metrics().step(), done[i]);
  }
  EXPECT_EQ(sink_.reports[1].progress().metrics().at("meshes_failed"), 1);  // a3
  EXPECT_EQ(sink_.reports[2].progress().metrics().at("meshes_failed"), 2);  // + broken

  ASSERT_EQ(sink_.headers.size(), 1u);
  EXPECT_EQ(sink_.headers[0].kind(), "result");
  EXPECT_EQ(sink_.headers[0].lease_id(), "lease-7");
  ASSERT_EQ(finished_.size(), 1u);
  EXPECT_EQ(finished_[0].state(), v1::JOB_STATE_SUCCEEDED);
  ASSERT_EQ(finished_[0].artifact_ids_size(), 1);
  EXPECT_EQ(finished_[0].artifact_ids(0), "art-result");
  EXPECT_EQ(finished_[0].metrics().at("meshes"), 6);
  EXPECT_EQ(finished_[0].metrics().at("failed"), 2);
  EXPECT_GE(finished_[0].metrics().at("seconds"), 0);

  const std::map<std::string, std::string> files = archive();
  for (const std::string stem : {"a0", "a1", "a2", "a4"}) {
    const int rings = stem[1] - '0' + 3;
    const std::int64_t V = ellipsoid_vertices(rings);
    ASSERT_TRUE(files.count(stem + "/predict_skeleton.npy")) << stem;
    EXPECT_EQ(npy_shape(files.at(stem + "/predict_skeleton.npy")), (std::vector<std::int64_t>{22, 3}));
    EXPECT_EQ(npy_shape(files.at(stem + "/predict_skin.npy")), (std::vector<std::int64_t>{V, 22}));
    EXPECT_EQ(npy_shape(files.at(stem + "/transformed_vertices.npy")), (std::vector<std::int64_t>{V, 3}));
    EXPECT_EQ(files.at(stem + ".glb"), "glTF-fake-job-3/" + stem + ".obj");
  }
  EXPECT_FALSE(files.count("a3/predict_skeleton.npy"));
  EXPECT_FALSE(files.count("broken/predict_skeleton.npy"));
  // The vertices are normalized into the competition's cube.
  absl::StatusOr<io::NpyArray> v = io::parse_npy(files.at("a0/transformed_vertices.npy"));
  ASSERT_TRUE(v.ok());
  double lo = 0, hi = 0;
  for (float x : v->to_float()) lo = std::min<double>(lo, x), hi = std::max<double>(hi, x);
  EXPECT_NEAR(hi, 1.0, 1e-5);
  EXPECT_NEAR(lo, -1.0, 1e-5);

  ASSERT_TRUE(files.count("results.json"));
  const json results = json::parse(files.at("results.json"));
  EXPECT_EQ(results["meshes"], 6);
  EXPECT_EQ(results["failed"], 2);
  EXPECT_EQ(results["skipped"], json::array({"README.txt"}));
  ASSERT_EQ(results["files"].size(), 6u);
  std::map<std::string, json> by_file;
  for (const json& f : results["files"]) by_file[f["file"].get<std::string>()] = f;
  EXPECT_EQ(by_file["a0.obj"]["status"], "ok");
  EXPECT_EQ(by_file["a0.obj"]["vertices"], ellipsoid_vertices(3));
  EXPECT_EQ(by_file["a0.obj"]["skin_model_id"], "job-1:ptcnn-skin");
  EXPECT_GE(by_file["a0.obj"]["seconds"].get<double>(), 0.25);
  EXPECT_EQ(by_file["a3.obj"]["status"], "FAILED_PRECONDITION");
  EXPECT_EQ(by_file["a3.obj"]["message"], "the rigger refused this one");
  EXPECT_EQ(by_file["broken.glb"]["status"], "INVALID_ARGUMENT");
  EXPECT_FALSE(by_file["broken.glb"]["message"].get<std::string>().empty());
  // The scratch directory is gone.
  EXPECT_FALSE(fs::exists(fs::path(options_.cache_dir) / "jobs" / "job-3" / "lease-7"));
}

TEST_F(BatchPredictJobTest, ACancelBetweenChunksStopsAndFinishesCancelled) {
  write_dataset({{"a.obj", ellipsoid_obj(3)}, {"b.obj", ellipsoid_obj(3)}, {"c.obj", ellipsoid_obj(3)}});
  options_.max_batch_size = 1;
  on_compute_ = [this] { flags_.cancel = true; };  // during the first chunk
  run_batch_predict(lease_, options_, ctx_);
  EXPECT_EQ(batches_.size(), 1u);
  EXPECT_EQ(sink_.reports.size(), 1u);
  EXPECT_TRUE(sink_.headers.empty());  // nothing uploaded
  ASSERT_EQ(finished_.size(), 1u);
  EXPECT_EQ(finished_[0].state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(finished_[0].artifact_ids_size(), 0);
}

TEST_F(BatchPredictJobTest, EveryMeshFailedIsAFailedJobNamingTheFirstError) {
  write_dataset({{"x.glb", "glTF garbage"}, {"y.obj", ellipsoid_obj(3)}});
  fail_suffix_ = "/y.obj";
  run_batch_predict(lease_, options_, ctx_);
  EXPECT_TRUE(sink_.headers.empty());
  ASSERT_EQ(finished_.size(), 1u);
  EXPECT_EQ(finished_[0].state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(finished_[0].error().find("every mesh failed"), std::string::npos) << finished_[0].error();
  EXPECT_NE(finished_[0].error().find("x.glb: INVALID_ARGUMENT"), std::string::npos) << finished_[0].error();
}

TEST_F(BatchPredictJobTest, ADatasetWithoutMeshesFailsSayingSo) {
  write_dataset({{"notes.txt", "hello"}, {".hidden.glb", "junk"}});
  run_batch_predict(lease_, options_, ctx_);
  EXPECT_TRUE(batches_.empty());
  ASSERT_EQ(finished_.size(), 1u);
  EXPECT_EQ(finished_[0].state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(finished_[0].error().find("holds no mesh files"), std::string::npos) << finished_[0].error();
}

TEST_F(BatchPredictJobTest, ALostLeaseOrAShutdownReportsNothingMore) {
  write_dataset({{"a.obj", ellipsoid_obj(3)}, {"b.obj", ellipsoid_obj(3)}});
  options_.max_batch_size = 1;
  on_compute_ = [this] { flags_.lost_ = true; };
  run_batch_predict(lease_, options_, ctx_);
  EXPECT_EQ(batches_.size(), 1u);
  EXPECT_TRUE(sink_.reports.empty());
  EXPECT_TRUE(finished_.empty());

  flags_.lost_ = false;
  batches_.clear();
  on_compute_ = [this] { shutdown_.request(); };
  run_batch_predict(lease_, options_, ctx_);
  EXPECT_EQ(batches_.size(), 1u);
  EXPECT_TRUE(sink_.headers.empty());
  EXPECT_TRUE(finished_.empty());  // the lease expires; the next attempt starts over
}

TEST_F(BatchPredictJobTest, ALeaseWithoutModelsFails) {
  write_dataset({{"a.obj", ellipsoid_obj(3)}});
  lease_.clear_models();
  run_batch_predict(lease_, options_, ctx_);
  EXPECT_TRUE(batches_.empty());
  ASSERT_EQ(finished_.size(), 1u);
  EXPECT_EQ(finished_[0].state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(finished_[0].error().find("no models"), std::string::npos);
}

TEST(ResultStem, UniqueAndSafeForTheArchive) {
  TakenStems taken;
  EXPECT_EQ(result_stem("hero.glb", taken), "hero");
  EXPECT_EQ(result_stem("hero.vrm", taken), "hero.vrm");
  EXPECT_EQ(result_stem("hero.vrm", taken), "hero-2");
  EXPECT_EQ(result_stem("hero-3.glb", taken), "hero-3");
  EXPECT_EQ(result_stem("hero.vrm", taken), "hero-4") << "hero-3 is taken";
  EXPECT_EQ(result_stem("back\\slash.obj", taken), "back_slash");
  EXPECT_EQ(result_stem("...obj", taken), "mesh");
  for (const std::string& s : taken.names) EXPECT_TRUE(io::check_zip_member_name(s).ok()) << s;
  // 100,000 files of one stem: linear (a list and a count from 2 each time took minutes).
  TakenStems many;
  for (int i = 0; i < 100'000; ++i) result_stem("a.glb", many);
  EXPECT_EQ(many.names.size(), 100'000u);
  EXPECT_EQ(result_stem("a.glb", many), "a-100000") << "a, a.glb, a-2 … a-99999, then this";
}

}  // namespace
}  // namespace autorig::worker
