// Predict end to end (issue 4 §5): the real rig-server and `mpirun -np 2 rig-worker` on
// loopback.  A VALID avatar comes back as a rigged GLB that imports again with 22 joints;
// rigctl writes the GLB and the competition layout; bad input gets a clear status and the
// server keeps serving after each.
#include "tests/integration/live_service.h"

#include "client/predict_output.h"
#include "core/mesh/competition_export.h"
#include "core/mesh/import.h"
#include "core/rig/skeleton.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <memory>

namespace autorig::itest {
namespace {

namespace fs = std::filesystem;
namespace v1 = autorig::v1;

class PredictE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    service_ = new LiveService(LiveServiceOptions{.ranks = 2, .server_flags = {}, .tokens = {}, .name = "predict"});
    service_->start();
    avatar_ = character_file(service_->data_dir());
  }
  static void TearDownTestSuite() {
    delete service_;
    service_ = nullptr;
  }

  static v1::PredictRequest request_for(const std::string& bytes, const std::string& hint, bool glb) {
    v1::PredictRequest r;
    r.mutable_mesh()->mutable_file()->set_data(bytes);
    r.mutable_mesh()->mutable_file()->set_format_hint(hint);
    r.mutable_options()->set_return_glb(glb);
    return r;
  }

  // The service still rigs a small valid mesh.
  static void expect_still_serving() {
    auto client = service_->client();
    v1::PredictResponse response;
    auto ctx = client->context();
    const grpc::Status st = client->stub().Predict(ctx.get(), request_for(box_obj(), "box.obj", false), &response);
    EXPECT_TRUE(st.ok()) << st.error_message() << "\n" << service_->logs_tail();
    EXPECT_EQ(response.joints_size(), 66);
  }

  static LiveService* service_;
  static std::string avatar_;
};

LiveService* PredictE2E::service_ = nullptr;
std::string PredictE2E::avatar_;

TEST_F(PredictE2E, ValidAvatarComesBackAsAGlbThatImportsWith22Joints) {
  const std::string bytes = client::read_file_bytes(avatar_);
  auto local = mesh::import_asset_bytes(bytes, avatar_);
  ASSERT_TRUE(local.ok()) << local.status();

  auto client = service_->client();
  v1::PredictResponse response;
  auto ctx = client->context();
  const grpc::Status st = client->stub().Predict(ctx.get(), request_for(bytes, avatar_, true), &response);
  ASSERT_TRUE(st.ok()) << st.error_message() << "\n" << service_->logs_tail();

  ASSERT_EQ(response.joints_size(), 3 * rig::kNumJoints);
  ASSERT_EQ(response.parents_size(), rig::kNumJoints);
  for (int j = 0; j < rig::kNumJoints; ++j) EXPECT_EQ(response.parents(j), rig::kParents[static_cast<std::size_t>(j)]);
  EXPECT_EQ(response.joint_names_size(), rig::kNumJoints);
  EXPECT_GE(response.batch_size(), 1u);
  EXPECT_FALSE(response.model().skeleton_model_id().empty());
  EXPECT_GT(response.timings().total_seconds(), 0.0);

  // The sparse skin covers every vertex of the mesh as the importer reads it, rows sum to 1.
  ASSERT_EQ(static_cast<std::int64_t>(response.skin().vertex_count()), local->vertex_count());
  const rig::StandardRig rig = client::rig_from_response(response, local->vertex_count());
  EXPECT_LT((rig.skin.colwise().sum().array() - 1.0f).abs().maxCoeff(), 1e-4f);
  // Joints in the mesh's own units: inside its bounding box (grown by 10 %).
  const Eigen::Vector3f lo = local->vertices.rowwise().minCoeff(), hi = local->vertices.rowwise().maxCoeff();
  const Eigen::Vector3f margin = 0.1f * (hi - lo);
  for (int j = 0; j < rig::kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) {
      EXPECT_GE(rig.joints(c, j), lo(c) - margin(c)) << "joint " << j;
      EXPECT_LE(rig.joints(c, j), hi(c) + margin(c)) << "joint " << j;
    }

  // The GLB imports again: 22 joints, every vertex, rigged.
  ASSERT_FALSE(response.glb().empty());
  auto again = mesh::import_asset_bytes(response.glb(), "glb");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->bones.size(), static_cast<std::size_t>(rig::kNumJoints));
  EXPECT_TRUE(again->rigged());
  EXPECT_EQ(again->vertex_count(), local->vertex_count());
}

TEST_F(PredictE2E, RigctlWritesTheGlbAndTheCompetitionLayout) {
  const fs::path out = fs::path(service_->data_dir()) / "rigctl-out";
  std::string stdout_text;
  const int code = run_command({rigctl_binary(), "predict", avatar_, "-o", (out / "a.glb").string(), "--npy",
                                (out / "a").string(), "--server", service_->address(), "--json"},
                               &stdout_text);
  ASSERT_EQ(code, 0) << stdout_text << "\n" << service_->logs_tail();
  const auto j = nlohmann::json::parse(stdout_text);
  EXPECT_EQ(j["joints"].size(), 22u);
  EXPECT_EQ(j["skin_top_k"], 22);  // --npy asks for the full skin

  auto glb = mesh::import_asset((out / "a.glb").string());
  ASSERT_TRUE(glb.ok()) << glb.status();
  EXPECT_EQ(glb->bones.size(), 22u);
  auto layout = mesh::read_competition_prediction((out / "a").string());
  ASSERT_TRUE(layout.ok()) << layout.status();
  EXPECT_EQ(layout->skin.cols(), glb->vertex_count());
  EXPECT_EQ(layout->vertices.cols(), glb->vertex_count());
  // The competition's normalized cube: the vertices span [−1, 1] on their longest axis.
  const Eigen::Vector3f extent = layout->vertices.rowwise().maxCoeff() - layout->vertices.rowwise().minCoeff();
  EXPECT_NEAR(extent.maxCoeff(), 2.0f, 1e-4f);
  EXPECT_LT(layout->joints.cwiseAbs().maxCoeff(), 1.5f);
  EXPECT_LT((layout->skin.colwise().sum().array() - 1.0f).abs().maxCoeff(), 1e-4f);
}

TEST_F(PredictE2E, RigctlRigsADirectory) {
  const fs::path in = fs::path(service_->data_dir()) / "meshes";
  fs::create_directories(in);
  for (const char* name : {"a.obj", "b.obj", "c.obj"}) {
    std::ofstream f(in / name);
    f << box_obj(3);
  }
  const fs::path out = fs::path(service_->data_dir()) / "dir-out";
  std::string stdout_text;
  const int code = run_command({rigctl_binary(), "predict", in.string(), "-o", out.string(), "--concurrency", "3",
                                "--server", service_->address(), "--json"},
                               &stdout_text);
  ASSERT_EQ(code, 0) << stdout_text;
  const auto j = nlohmann::json::parse(stdout_text);
  EXPECT_EQ(j["ok"], 3);
  EXPECT_EQ(j["failed"], 0);
  for (const char* name : {"a.glb", "b.glb", "c.glb"}) EXPECT_TRUE(fs::exists(out / name)) << name;
}

TEST_F(PredictE2E, InvalidMeshIsInvalidArgumentWithAMessage) {
  auto client = service_->client();
  for (const auto& [bytes, hint] : {std::pair<std::string, std::string>{"this is not a mesh", "glb"},
                                    {"glTF\x02\x00\x00\x00garbage", "x.glb"},
                                    {"", "obj"},
                                    {"v 0 0 0\nv 1 0 0\nf 1 2 9\n", "bad.obj"}}) {
    v1::PredictResponse response;
    auto ctx = client->context();
    const grpc::Status st = client->stub().Predict(ctx.get(), request_for(bytes, hint, false), &response);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << hint << ": " << st.error_message();
    EXPECT_FALSE(st.error_message().empty()) << hint;
  }
  // Arrays: a face index out of range, and the wrong number of caller joints.
  {
    v1::PredictRequest r;
    for (float x : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}) r.mutable_mesh()->mutable_arrays()->add_vertices(x);
    for (int f : {0, 1, 7}) r.mutable_mesh()->mutable_arrays()->add_faces(f);
    v1::PredictResponse response;
    auto ctx = client->context();
    EXPECT_EQ(client->stub().Predict(ctx.get(), r, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    v1::PredictRequest r = request_for(box_obj(), "box.obj", false);
    r.add_joints(1.0f);
    v1::PredictResponse response;
    auto ctx = client->context();
    EXPECT_EQ(client->stub().Predict(ctx.get(), r, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  expect_still_serving();
}

TEST_F(PredictE2E, RigctlExitStatusesSayWhatWentWrong) {
  const fs::path bad = fs::path(service_->data_dir()) / "bad.glb";
  {
    std::ofstream f(bad);
    f << "not a mesh";
  }
  std::string out;
  EXPECT_EQ(run_command({rigctl_binary(), "predict", bad.string(), "--server", service_->address()}, &out), 3);
  EXPECT_EQ(run_command({rigctl_binary(), "jobs", "no-such-job", "--server", service_->address()}, &out), 4);
  EXPECT_EQ(run_command({rigctl_binary(), "predict", "--server", service_->address()}, &out), 2);
  // Nothing listens on port 1.
  EXPECT_EQ(run_command({rigctl_binary(), "jobs", "--server", "127.0.0.1:1", "--timeout", "3"}, &out), 5);
  expect_still_serving();
}

}  // namespace
}  // namespace autorig::itest
