// Batch-prediction jobs end to end with the real rig-server and `mpirun -np 2 rig-worker`:
// a zip of two VALID avatars and a corrupt file is uploaded, the job streams progress to
// SUCCEEDED, and its one result archive holds results.json (2 ok, 1 INVALID_ARGUMENT), a
// GLB per avatar that imports again with 22 joints, and the competition layout with the
// avatar's vertex count.  A SetServingModel after the submission (and before the lease) does
// not change the job's models.  rigctl predict-job then runs the same dataset and unpacks the
// archive.
#include "tests/integration/job_events.h"
#include "tests/integration/live_service.h"

#include "client/artifact_commands.h"
#include "core/io/npy.h"
#include "core/io/zip_writer.h"
#include "core/mesh/import.h"
#include "core/mesh/zip_reader.h"
#include "core/models/model.h"
#include "core/rig/skeleton.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace autorig::itest {
namespace {

// The pair a batch job is pinned to when it names none: the served defaults.
const std::string kServedSkeleton = std::string("builtin:") + models::kServedSkeletonModel;
const std::string kServedSkin = std::string("builtin:") + models::kServedSkinModel;

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

std::string read_all(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The two smallest VALID avatars (GLB); a synthetic character for both when the shared data
// is absent.
std::vector<fs::path> small_avatars(const std::string& scratch) {
  std::vector<fs::path> glbs;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(AUTORIG_SHARED_DATA_DIR "/valid", ec))
    if (e.path().extension() == ".glb") glbs.push_back(e.path());
  std::sort(glbs.begin(), glbs.end(), [](const fs::path& a, const fs::path& b) {
    return std::make_pair(fs::file_size(a), a) < std::make_pair(fs::file_size(b), b);
  });
  if (glbs.size() >= 2) return {glbs[0], glbs[1]};
  const fs::path one = character_file(scratch);
  return {one, one};
}

std::map<std::string, std::string> unzip(const std::string& bytes) {
  std::map<std::string, std::string> out;
  absl::StatusOr<mesh::ZipReader> reader = mesh::ZipReader::open(bytes, "results.zip");
  EXPECT_TRUE(reader.ok()) << reader.status();
  if (!reader.ok()) return out;
  for (std::size_t i = 0; i < reader->members().size(); ++i) {
    absl::StatusOr<std::string> m = reader->extract(i, 1ull << 30);
    EXPECT_TRUE(m.ok()) << m.status();
    if (m.ok()) out[reader->members()[i].name] = std::move(*m);
  }
  return out;
}

std::vector<std::int64_t> npy_shape(const std::string& bytes) {
  absl::StatusOr<io::NpyArray> a = io::parse_npy(bytes, "member");
  EXPECT_TRUE(a.ok()) << a.status();
  return a.ok() ? a->shape : std::vector<std::int64_t>{};
}

class BatchPredictE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    service_ = std::make_unique<LiveService>(LiveServiceOptions{
        .ranks = 2,
        // Chunks of two meshes: the avatars together (one per rank), then the broken file.
        .server_flags = {"--lease-timeout-ms", "8000", "--heartbeat-interval-ms", "1000", "--max-batch-size", "2"},
        .tokens = {},
        .name = "batch-predict"});
    service_->start();
    client_ = service_->client();
  }
  std::unique_ptr<LiveService> service_;
  std::unique_ptr<client::ServiceClient> client_;
};

TEST_F(BatchPredictE2E, RigsEveryMeshOfAnUploadedZipIntoOneArchive) {
  const std::vector<fs::path> avatars = small_avatars(service_->data_dir());
  const std::vector<std::string> names = {"avatar_a.glb", "avatar_b.glb"};
  io::ZipWriter dataset;
  ASSERT_TRUE(dataset.add(names[0], read_all(avatars[0])).ok());
  ASSERT_TRUE(dataset.add(names[1], read_all(avatars[1])).ok());
  ASSERT_TRUE(dataset.add("broken.glb", std::string("glTF\x02\x00\x00\x00", 8) + "not a binary glTF at all").ok());
  const fs::path zip_path = fs::path(service_->data_dir()) / "meshes.zip";
  ASSERT_TRUE(dataset.save(zip_path.string()).ok());
  const v1::Artifact uploaded = client::upload_dataset(*client_, zip_path.string());
  ASSERT_FALSE(uploaded.id().empty());

  v1::SubmitJobRequest request;
  request.set_idempotency_key("batch-e2e");
  request.mutable_spec()->mutable_batch_predict()->set_dataset_id(uploaded.id());
  request.mutable_spec()->mutable_batch_predict()->mutable_options()->set_return_glb(true);
  // No pool while the job is submitted and the serving pair changes, so the lease is
  // granted after the change: the models must come from the job's pinned spec.
  service_->stop_workers();
  const std::string job = submit(*client_, request);
  ASSERT_FALSE(job.empty());
  {
    v1::SetServingModelRequest set;
    set.set_skeleton_model_id("builtin:pct-baseline-skeleton");
    set.set_skin_model_id("builtin:pct-baseline-skin");
    v1::SetServingModelResponse serving;
    auto ctx = client_->context();
    const grpc::Status st = client_->stub().SetServingModel(ctx.get(), set, &serving);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  const v1::Job queued = get_job(*client_, job);
  EXPECT_EQ(queued.state(), v1::JOB_STATE_QUEUED);
  EXPECT_EQ(queued.spec().batch_predict().skeleton_model_id(), kServedSkeleton);
  EXPECT_EQ(queued.spec().batch_predict().skin_model_id(), kServedSkin);
  service_->start_workers();
  v1::Job end;
  const std::vector<v1::JobEvent> events = follow_to_end(*client_, job, &end);
  ASSERT_EQ(end.state(), v1::JOB_STATE_SUCCEEDED) << end.error() << "\n" << service_->logs_tail();
  EXPECT_TRUE(contiguous(events));
  EXPECT_EQ(end.spec().batch_predict().skeleton_model_id(), kServedSkeleton);
  EXPECT_EQ(end.spec().batch_predict().skin_model_id(), kServedSkin);
  EXPECT_EQ(end.progress().step(), 3);
  EXPECT_EQ(end.progress().steps(), 3);

  // Progress: meshes done, increasing to all three.
  std::vector<std::int64_t> done;
  for (const v1::JobEvent& e : events)
    if (e.has_metrics() && e.metrics().values().count("meshes_done"))
      done.push_back(static_cast<std::int64_t>(e.metrics().values().at("meshes_done")));
  EXPECT_EQ(done, (std::vector<std::int64_t>{2, 3}));  // after each chunk

  std::string result_id;
  for (const v1::Artifact& a : end.artifacts())
    if (a.kind() == "result") result_id = a.id();
  ASSERT_FALSE(result_id.empty()) << end.DebugString();
  const fs::path result_path = fs::path(service_->data_dir()) / "results.zip";
  client::download_artifact(*client_, result_id, result_path.string());
  const std::map<std::string, std::string> files = unzip(read_all(result_path));

  ASSERT_TRUE(files.count("results.json"));
  const nlohmann::json results = nlohmann::json::parse(files.at("results.json"));
  EXPECT_EQ(results["meshes"], 3);
  EXPECT_EQ(results["failed"], 1);
  std::map<std::string, nlohmann::json> by_file;
  for (const nlohmann::json& f : results["files"]) by_file[f["file"].get<std::string>()] = f;
  ASSERT_EQ(by_file.size(), 3u) << results.dump(2);
  EXPECT_EQ(by_file["broken.glb"]["status"], "INVALID_ARGUMENT") << results.dump(2);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const nlohmann::json& f = by_file[names[i]];
    ASSERT_EQ(f["status"], "ok") << results.dump(2);
    EXPECT_EQ(f["skeleton_model_id"], kServedSkeleton);
    EXPECT_EQ(f["skin_model_id"], kServedSkin);
    const std::string stem = f["stem"];
    absl::StatusOr<mesh::RiggedAsset> local = mesh::import_asset(avatars[i].string());
    ASSERT_TRUE(local.ok()) << local.status();
    const std::int64_t N = local->vertex_count();
    EXPECT_EQ(f["vertices"], N);
    ASSERT_TRUE(files.count(stem + ".glb")) << stem;
    absl::StatusOr<mesh::RiggedAsset> again = mesh::import_asset_bytes(files.at(stem + ".glb"), "glb");
    ASSERT_TRUE(again.ok()) << again.status();
    EXPECT_EQ(again->bones.size(), static_cast<std::size_t>(rig::kNumJoints));
    EXPECT_EQ(again->vertex_count(), N);
    EXPECT_EQ(npy_shape(files.at(stem + "/predict_skeleton.npy")), (std::vector<std::int64_t>{22, 3}));
    EXPECT_EQ(npy_shape(files.at(stem + "/predict_skin.npy")), (std::vector<std::int64_t>{N, 22}));
    EXPECT_EQ(npy_shape(files.at(stem + "/transformed_vertices.npy")), (std::vector<std::int64_t>{N, 3}));
  }

  // The first chunk (the two avatars) was split over both ranks, as a Predict batch is; the
  // broken file of the second never reached the pool.
  const std::string worker_log = read_all(fs::path(service_->data_dir()) / "worker.log");
  EXPECT_NE(worker_log.find("event=share_rigged rank=1 batch=" + job + "/0 items=1"), std::string::npos)
      << service_->logs_tail();
  EXPECT_NE(worker_log.find("event=share_rigged rank=0 batch=" + job + "/0 items=1"), std::string::npos);
  EXPECT_EQ(worker_log.find("batch=" + job + "/1 "), std::string::npos);

  // rigctl predict-job on a directory of the same files (zipped and uploaded by rigctl),
  // the archive unpacked into a directory.
  const fs::path in = fs::path(service_->data_dir()) / "meshes";
  fs::create_directories(in);
  fs::copy_file(avatars[0], in / names[0]);
  fs::copy_file(avatars[1], in / names[1]);
  { std::ofstream(in / "broken.glb", std::ios::binary) << "glTF not a binary glTF"; }
  { std::ofstream(in / "notes.txt") << "not a mesh: rigctl leaves it out"; }
  const fs::path out = fs::path(service_->data_dir()) / "rigctl-batch";
  std::string stdout_text;
  const int code = run_command({rigctl_binary(), "predict-job", in.string(), "-o", out.string(), "--key",
                                "batch-e2e-rigctl", "--server", service_->address(), "--json"},
                               &stdout_text);
  ASSERT_EQ(code, 0) << stdout_text << "\n" << service_->logs_tail();
  ASSERT_TRUE(fs::exists(out / "results.json")) << stdout_text;
  const nlohmann::json again = nlohmann::json::parse(read_all(out / "results.json"));
  EXPECT_EQ(again["meshes"], 3);
  EXPECT_EQ(again["failed"], 1);
  EXPECT_EQ(again["skipped"], nlohmann::json::array());
  // Submitted after the SetServingModel: this job runs the pair serving now.
  EXPECT_EQ(again["skeleton_model_id"], "builtin:pct-baseline-skeleton");
  const std::string stem = by_file[names[0]]["stem"];
  EXPECT_TRUE(fs::exists(out / stem / "predict_skin.npy"));
  EXPECT_FALSE(fs::exists(out / (stem + ".glb")));  // no --glb
}

}  // namespace
}  // namespace autorig::itest
