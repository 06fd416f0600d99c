// Rigger: mesh → 22-joint rig.  Untrained reduced-width models (the networks themselves are
// pinned by the parity tests); what is checked here is the path around them.
#include "core/predict/rigger.h"

#include "core/nn/checkpoint.h"
#include "core/synth/humanoid.h"
#include "tests/models/tiny_model.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>

namespace autorig::predict {
namespace {

// The baseline's transfer (no pruning): an untrained network's near-uniform skin would be
// pruned to its argmax, which ties can flip between otherwise equal runs.
RiggerOptions small_cloud() {
  RiggerOptions o;
  o.num_points = 256;
  o.vertex_samples = 128;
  o.transfer = {};
  // One cloud, not mirrored: the path around the networks (CloudsAreAveragedPerMesh and
  // mirror_average_test.cpp have the test-time averages).
  o.clouds = 1;
  o.mirror_average = false;
  return o;
}

std::unique_ptr<Rigger> make_rigger(bool with_skeleton = true) {
  return std::make_unique<Rigger>(
      with_skeleton ? models::make_skeleton_model<float>(testing::tiny_model("ptcnn-skeleton")) : nullptr,
      models::make_skin_model<float>(testing::tiny_model("ptcnn-skin")), nullptr, small_cloud());
}

class RiggerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    a_ = new synth::SyntheticCharacter(synth::generate_humanoid(1));
    b_ = new synth::SyntheticCharacter(synth::generate_humanoid(2));
  }
  static void TearDownTestSuite() {
    delete a_;
    delete b_;
  }
  static RigRequest request(const synth::SyntheticCharacter& c, std::uint64_t seed = 5) {
    return RigRequest{&c.asset.vertices, &c.asset.faces, std::nullopt, seed};
  }
  static synth::SyntheticCharacter* a_;
  static synth::SyntheticCharacter* b_;
};
synth::SyntheticCharacter* RiggerTest::a_ = nullptr;
synth::SyntheticCharacter* RiggerTest::b_ = nullptr;

TEST_F(RiggerTest, TheServedSkinHasAtMostFourInfluencesAVertex) {
  RiggerOptions served;  // the defaults: pruned
  served.num_points = 256;
  served.vertex_samples = 128;
  auto rigger = std::make_unique<Rigger>(models::make_skeleton_model<float>(testing::tiny_model("ptcnn-skeleton")),
                                         models::make_skin_model<float>(testing::tiny_model("ptcnn-skin")), nullptr,
                                         served);
  const RigRequest requests[] = {request(*a_)};
  auto results = rigger->rig(requests);
  ASSERT_TRUE(results.ok()) << results.status();
  const auto& skin = (*results)[0].rig.skin;
  EXPECT_LE((skin.array() > 0).colwise().count().maxCoeff(), 4);
  EXPECT_LT((skin.colwise().sum().array() - 1).abs().maxCoeff(), 1e-5);
}

TEST_F(RiggerTest, RigsEveryVertexWithNormalizedSkin) {
  auto rigger = make_rigger();
  const RigRequest requests[] = {request(*a_), request(*b_)};
  auto results = rigger->rig(requests);
  ASSERT_TRUE(results.ok()) << results.status();
  ASSERT_EQ(results->size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const auto& rig = (*results)[static_cast<std::size_t>(i)].rig;
    const auto& vertices = *requests[i].vertices;
    EXPECT_TRUE(rig.joints.allFinite());
    ASSERT_EQ(rig.skin.rows(), rig::kNumJoints);
    ASSERT_EQ(rig.skin.cols(), vertices.cols());
    EXPECT_LT((rig.skin.colwise().sum().array() - 1).abs().maxCoeff(), 1e-5);
    EXPECT_GE(rig.skin.minCoeff(), 0.0f);
    // Joints come back in the mesh's units: inside a slightly grown bounding box.
    const Eigen::Vector3f lo = vertices.rowwise().minCoeff(), hi = vertices.rowwise().maxCoeff();
    const Eigen::Vector3f margin = (hi - lo) * 0.5f;
    EXPECT_TRUE(((rig.joints.colwise() - (lo - margin)).array() >= 0).all());
    EXPECT_TRUE(((rig.joints.colwise() - (hi + margin)).array() <= 0).all());
  }
}

TEST_F(RiggerTest, ABatchGivesEachMeshWhatItGetsAlone) {
  auto rigger = make_rigger();
  const RigRequest both[] = {request(*a_), request(*b_)};
  const RigRequest only_b[] = {request(*b_)};
  auto together = rigger->rig(both);
  auto alone = rigger->rig(only_b);
  ASSERT_TRUE(together.ok() && alone.ok());
  EXPECT_LT(((*together)[1].rig.joints - (*alone)[0].rig.joints).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT(((*together)[1].rig.skin - (*alone)[0].rig.skin).cwiseAbs().maxCoeff(), 1e-4);
}

// Several clouds a mesh (core/predict/cloud_ensemble.h): another answer than one cloud, the
// mesh's clouds kept together in a batch (one mesh a forward here), and every vertex skinned.
TEST_F(RiggerTest, CloudsAreAveragedPerMesh) {
  RiggerOptions three = small_cloud();
  three.clouds = 3;
  three.max_clouds_per_forward = 3;
  auto one_cloud = make_rigger();
  Rigger rigger(models::make_skeleton_model<float>(testing::tiny_model("ptcnn-skeleton")),
                models::make_skin_model<float>(testing::tiny_model("ptcnn-skin")), nullptr, three);
  const RigRequest both[] = {request(*a_), request(*b_)};
  const RigRequest only_b[] = {request(*b_)};
  auto together = rigger.rig(both), alone = rigger.rig(only_b), single = one_cloud->rig(only_b);
  ASSERT_TRUE(together.ok() && alone.ok() && single.ok()) << together.status();
  EXPECT_LT(((*together)[1].rig.joints - (*alone)[0].rig.joints).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT(((*together)[1].rig.skin - (*alone)[0].rig.skin).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_GT(((*alone)[0].rig.joints - (*single)[0].rig.joints).cwiseAbs().maxCoeff(), 1e-6);
  const auto& skin = (*alone)[0].rig.skin;
  ASSERT_EQ(skin.cols(), b_->asset.vertices.cols());
  EXPECT_LT((skin.colwise().sum().array() - 1).abs().maxCoeff(), 1e-5);
  RiggerOptions none = small_cloud();
  none.clouds = 0;
  EXPECT_THROW(Rigger(nullptr, nullptr, nullptr, none), std::invalid_argument);
}

TEST_F(RiggerTest, SameSeedSameAnswerOtherSeedOtherSample) {
  auto rigger = make_rigger();
  const RigRequest s5[] = {request(*a_, 5)};
  const RigRequest s6[] = {request(*a_, 6)};
  auto first = rigger->rig(s5), again = rigger->rig(s5), other = rigger->rig(s6);
  ASSERT_TRUE(first.ok() && again.ok() && other.ok());
  EXPECT_EQ((*first)[0].rig.joints, (*again)[0].rig.joints);
  EXPECT_EQ((*first)[0].rig.skin, (*again)[0].rig.skin);
  EXPECT_NE((*first)[0].rig.skin, (*other)[0].rig.skin);
}

TEST_F(RiggerTest, FollowsTheMeshUnitsAndPlacement) {
  // Scaling and moving the mesh scales and moves the predicted joints (normalization).
  auto rigger = make_rigger();
  mesh::Matrix3Xf moved = (a_->asset.vertices * 100.0f).colwise() + Eigen::Vector3f(3, -40, 7);
  const RigRequest original[] = {request(*a_)};
  const RigRequest transformed[] = {RigRequest{&moved, &a_->asset.faces, std::nullopt, 5}};
  auto r0 = rigger->rig(original), r1 = rigger->rig(transformed);
  ASSERT_TRUE(r0.ok() && r1.ok());
  const JointMatrix expected = ((*r0)[0].rig.joints * 100.0f).colwise() + Eigen::Vector3f(3, -40, 7);
  EXPECT_LT(((*r1)[0].rig.joints - expected).cwiseAbs().maxCoeff(), 2e-3 * 100);
  EXPECT_LT(((*r1)[0].rig.skin - (*r0)[0].rig.skin).cwiseAbs().maxCoeff(), 1e-3);
}

TEST_F(RiggerTest, CallerJointsAreKeptAndDriveTheSkin) {
  auto rigger = make_rigger(/*with_skeleton=*/false);
  RigRequest with_joints = request(*a_);
  with_joints.joints = a_->rig.joints;
  const RigRequest requests[] = {with_joints};
  auto results = rigger->rig(requests);
  ASSERT_TRUE(results.ok()) << results.status();
  EXPECT_EQ((*results)[0].rig.joints, a_->rig.joints);
  JointMatrix shifted = a_->rig.joints;
  shifted.col(rig::kNumJoints - 1) += Eigen::Vector3f(0.2f, 0, 0);
  RigRequest other = with_joints;
  other.joints = shifted;
  const RigRequest others[] = {other};
  auto moved = rigger->rig(others);
  ASSERT_TRUE(moved.ok());
  EXPECT_NE((*moved)[0].rig.skin, (*results)[0].rig.skin);

  const RigRequest without[] = {request(*a_)};
  auto missing = rigger->rig(without);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(missing.status().message().find("no skeleton model"), std::string::npos);
}

TEST_F(RiggerTest, BadMeshesAreInvalidArgumentNamingTheRequest) {
  auto rigger = make_rigger();
  mesh::Matrix3Xf nan_vertices = a_->asset.vertices;
  nan_vertices(1, 3) = std::numeric_limits<float>::quiet_NaN();
  mesh::Matrix3Xi bad_faces = a_->asset.faces;
  bad_faces(2, 0) = static_cast<int>(a_->asset.vertices.cols());
  mesh::Matrix3Xf collapsed = mesh::Matrix3Xf::Ones(3, 300);
  const mesh::Matrix3Xf few = a_->asset.vertices.leftCols(10);
  const mesh::Matrix3Xi none(3, 0);
  const mesh::Matrix3Xi degenerate = mesh::Matrix3Xi::Zero(3, 5);  // every face (0, 0, 0)
  const struct {
    RigRequest request;
    const char* message;
  } cases[] = {
      {RigRequest{&nan_vertices, &a_->asset.faces, std::nullopt, 0}, "NaN"},
      {RigRequest{&a_->asset.vertices, &bad_faces, std::nullopt, 0}, "out of range"},
      {RigRequest{&collapsed, &none, std::nullopt, 0}, "extent"},
      {RigRequest{&few, &none, std::nullopt, 0}, "no faces"},
      {RigRequest{nullptr, nullptr, std::nullopt, 0}, "no vertices"},
      {RigRequest{&a_->asset.vertices, &degenerate, std::nullopt, 0}, "zero area"},
  };
  for (const auto& c : cases) {
    const RigRequest requests[] = {request(*a_), c.request};
    auto results = rigger->rig(requests);
    ASSERT_EQ(results.status().code(), absl::StatusCode::kInvalidArgument) << c.message;
    EXPECT_NE(results.status().message().find("request 1"), std::string::npos) << results.status();
    EXPECT_NE(results.status().message().find(c.message), std::string::npos) << results.status();
  }
}

TEST_F(RiggerTest, LoadsCheckpointsAndRejectsTheWrongKind) {
  const auto dir = std::filesystem::path(::testing::TempDir()) / "rigger_ckpt";
  std::filesystem::create_directories(dir);
  const auto save = [&](const models::Model<float>& model, const std::string& file) {
    nn::CheckpointData data;
    data.model_config = model.config();
    nn::capture_model(model.params(), data);
    const std::string path = (dir / file).string();
    EXPECT_TRUE(nn::save_checkpoint(path, data).ok());
    return path;
  };
  auto reference = make_rigger();
  const std::string skeleton = save(*reference->skeleton_model(), "skeleton.ckpt");
  const std::string skin = save(*reference->skin_model(), "skin.ckpt");
  auto loaded = Rigger::from_checkpoints(skeleton, skin, nullptr, small_cloud());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  const RigRequest requests[] = {request(*a_)};
  auto expected = reference->rig(requests), got = (*loaded)->rig(requests);
  ASSERT_TRUE(expected.ok() && got.ok());
  EXPECT_EQ((*expected)[0].rig.joints, (*got)[0].rig.joints);
  EXPECT_EQ((*expected)[0].rig.skin, (*got)[0].rig.skin);

  auto swapped = Rigger::from_checkpoints(skin, skeleton, nullptr);
  EXPECT_EQ(swapped.status().code(), absl::StatusCode::kInvalidArgument);
  auto absent = Rigger::from_checkpoints((dir / "nope.ckpt").string(), "", nullptr);
  EXPECT_EQ(absent.status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace autorig::predict
