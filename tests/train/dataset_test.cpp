// Dataset split by identity, file lists, samples and augmentation, epoch plans.
#include "core/rig/skeleton.h"
#include "core/synth/humanoid.h"
#include "core/train/dataset.h"
#include "core/train/sample.h"
#include "tests/train/tiny_config.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>

namespace autorig::train {
namespace {

namespace fs = std::filesystem;

TEST(Dataset, IdentityOfValidNames) {
  EXPECT_EQ(identity_of("AIAN_F_1_Busi"), "AIAN_F_1");
  EXPECT_EQ(identity_of("White_M_12_Casual"), "White_M_12");
  EXPECT_EQ(identity_of("NHPI_F_3_Milit_extra"), "NHPI_F_3");
  EXPECT_EQ(identity_of("manny_med_mod"), "manny_med_mod");  // not <Group>_<F|M>_<n>_…
  EXPECT_EQ(identity_of("AIAN_X_1_Busi"), "AIAN_X_1_Busi");
  EXPECT_EQ(identity_of("AIAN_F_one_Busi"), "AIAN_F_one_Busi");
}

TEST(Dataset, SplitIsSeededDeterministicAndByIdentity) {
  std::vector<std::string> ids;
  for (int i = 0; i < 20; ++i) ids.push_back("G_F_" + std::to_string(i));
  const auto a = validation_identities(ids, 0.25, 3);
  const auto b = validation_identities(ids, 0.25, 3);
  std::vector<std::string> shuffled(ids.rbegin(), ids.rend());
  EXPECT_EQ(a, b);
  EXPECT_EQ(validation_identities(shuffled, 0.25, 3), a);  // input order does not matter
  EXPECT_EQ(a.size(), 5u);
  EXPECT_NE(validation_identities(ids, 0.25, 4), a);
  EXPECT_TRUE(validation_identities(ids, 0.0, 3).empty());
  EXPECT_EQ(validation_identities({"a", "b"}, 0.01, 1).size(), 1u);  // at least one
  EXPECT_EQ(validation_identities({"a", "b"}, 0.99, 1).size(), 1u);  // at least one left to train
}

TEST(Dataset, ListFilesFromDirectoriesAndLists) {
  const fs::path dir = fs::temp_directory_path() / ("autorig_list_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "d");
  for (const char* f : {"d/b.glb", "d/a.fbx", "d/c.obj", "d/notes.md"}) std::ofstream(dir / f) << "x";
  std::ofstream(dir / "set.txt") << "# comment\nd/a.fbx\n\n  d/b.glb  \n";
  DataConfig c;
  c.paths = {(dir / "d").string(), (dir / "set.txt").string()};
  auto files = list_data_files(c);
  ASSERT_TRUE(files.ok()) << files.status();
  const std::vector<std::string> want = {(dir / "d/a.fbx").string(), (dir / "d/b.glb").string(),
                                         (dir / "d/a.fbx").string(), (dir / "d/b.glb").string()};
  EXPECT_EQ(*files, want);
  c.paths = {(dir / "missing").string()};
  EXPECT_EQ(list_data_files(c).status().code(), absl::StatusCode::kNotFound);
  // Files that do not import are skipped with a warning, not an error of the whole load.
  c.paths = {(dir / "d").string()};
  c.synthetic_train = 1;
  c.synthetic_cells_per_height = 30;
  c.synthetic_min_vertices = c.synthetic_max_vertices = 0;
  auto d = load_dataset(c, nullptr);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->warnings.size(), 2u);
  EXPECT_EQ(d->real_train, 0);
  EXPECT_EQ(d->train.size(), 1u);
  fs::remove_all(dir);
}

Character tiny_character(std::uint64_t seed) {
  synth::SynthOptions o;
  o.cells_per_height = 30;
  o.min_vertices = o.max_vertices = 0;
  auto s = synth::generate_humanoid(seed, o);
  auto c = make_character("s", "s", true, std::move(s.asset), std::move(s.rig));
  EXPECT_TRUE(c.ok());
  return std::move(*c);
}

TEST(Sample, NormalizedDeterministicAndShaped) {
  const Character c = tiny_character(11);
  EXPECT_NEAR(c.vertices.cwiseAbs().maxCoeff(), 1.0f, 1e-5f);
  SampleRequest req;
  req.points = 128;
  req.vertex_samples = 64;
  req.vertex_poses = 2;
  nn::Rng r1(5), r2(5);
  const Sample a = make_sample(c, req, r1), b = make_sample(c, req, r2);
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.points.cols(), 128);
  EXPECT_EQ(a.skin.rows(), 22);
  EXPECT_EQ(a.poses.cols(), 3 * 22 * 2);
  for (nn::Index i = 0; i < a.skin.cols(); ++i) EXPECT_NEAR(a.skin.col(i).sum(), 1.0f, 1e-4f);
}

// Test-time resampling: K clouds of the same body, the first the one-cloud sample's, the
// others other draws, and every other part of the sample unchanged.
TEST(Sample, MoreCloudsOfTheSameBody) {
  const Character c = tiny_character(11);
  SampleRequest req;
  req.points = 128;
  req.vertex_samples = 64;
  req.keep_vertices = 50;
  req.repose_angle_deg = 30;
  nn::Rng r1(5), r3(5);
  const Sample one = make_sample(c, req, r1);
  req.clouds = 3;
  const Sample three = make_sample(c, req, r3);
  ASSERT_EQ(three.points.cols(), 3 * 128);
  ASSERT_EQ(three.skin.cols(), 3 * 128);
  EXPECT_EQ(three.points.leftCols(128), one.points);
  EXPECT_NE(three.points.middleCols(128, 128), one.points);
  EXPECT_EQ(three.joints, one.joints) << "the same re-posed body";
  EXPECT_EQ(three.vertices, one.vertices);
  for (nn::Index i = 0; i < three.skin.cols(); ++i) EXPECT_NEAR(three.skin.col(i).sum(), 1.0f, 1e-4f);
}

TEST(Sample, MirrorSwapsLeftAndRight) {
  const Character c = tiny_character(12);
  AugmentConfig aug;
  aug.mirror_probability = 1.0;
  SampleRequest req;
  req.augment = &aug;
  req.points = 64;
  req.vertex_samples = 64;
  req.keep_vertices = 0;
  nn::Rng rng(1);
  const Sample s = make_sample(c, req, rng);
  // Mirroring keeps the bounding box centred, so x → −x exactly; joint l_hand of the
  // mirrored character is the reflected r_hand of the original.
  for (int j = 0; j < rig::kNumJoints; ++j) {
    const int m = rig::mirror_joint(j);
    EXPECT_NEAR(s.joints(0, j), -c.joints(0, m), 1e-5f) << j;
    EXPECT_NEAR(s.joints(1, j), c.joints(1, m), 1e-5f) << j;
  }
  // The vertex skin rows follow: weight on l_* of the mirrored mesh = weight on r_* of the original.
  ASSERT_EQ(s.vertex_skin.cols(), c.skin.cols());
  for (int j = 0; j < rig::kNumJoints; ++j)
    EXPECT_EQ(s.vertex_skin.row(j), c.skin.row(rig::mirror_joint(j))) << j;
}

// 64 points (32 vertices), every vertex kept, augmented by `aug`, drawn from seed `seed`.
Sample augmented_sample(const Character& c, const AugmentConfig& aug, std::uint64_t seed) {
  SampleRequest req;
  req.augment = &aug;
  req.points = 64;
  req.vertex_samples = 32;
  req.keep_vertices = 0;
  nn::Rng rng(seed);
  return make_sample(c, req, rng);
}

TEST(Sample, ReposeRotateScaleRenormalize) {
  const Character c = tiny_character(13);
  AugmentConfig aug;
  aug.repose_probability = aug.rotate_probability = aug.scale_probability = 1.0;
  const Sample s = augmented_sample(c, aug, 2);
  EXPECT_NEAR(s.vertices.cwiseAbs().maxCoeff(), 1.0f, 1e-4f);  // normalized again
  EXPECT_GT((s.joints - c.joints).cwiseAbs().maxCoeff(), 1e-2f);
  // Bone lengths change only by the (≤ 10 % per axis) scale and renormalization, not by posing.
  const double l0 = (c.joints.col(9) - c.joints.col(8)).norm();
  const double l1 = (s.joints.col(9) - s.joints.col(8)).norm();
  EXPECT_NEAR(l1 / l0, 1.0, 0.35);
}

TEST(Sample, ProportionsShortenTheLimbs) {
  const Character c = tiny_character(13);
  AugmentConfig aug;
  aug.proportion_probability = 1.0;
  aug.head_scale_max = 2.0;
  aug.limb_scale_min = 0.5;
  aug.limb_scale_max = 0.6;  // limbs at most 0.6 of their length
  const Sample s = augmented_sample(c, aug, 3);
  EXPECT_NEAR(s.vertices.cwiseAbs().maxCoeff(), 1.0f, 1e-4f);  // normalized again
  // Relative to the spine (hips → chest), the legs are shorter: upper leg → foot.
  auto ratio = [](const rig::JointMatrix& j) {
    return (j.col(rig::kLFoot) - j.col(rig::kLUpperLeg)).norm() / (j.col(rig::kChest) - j.col(rig::kHips)).norm();
  };
  EXPECT_LT(ratio(s.joints), 0.65f * ratio(c.joints));
  EXPECT_GT(ratio(s.joints), 0.45f * ratio(c.joints));
}

TEST(Sample, MirrorPartners) {
  mesh::Matrix3Xf p(3, 4);
  p << -0.5f, 0.5f, 0.0f, 0.3f,  //
      0.1f, 0.1f, 0.2f, 0.9f,    //
      0.0f, 0.0f, 0.0f, 0.0f;
  const auto m = mirror_partners(p, Eigen::Vector3f::Zero(), Eigen::Vector3f::UnitX(), 0.01);
  EXPECT_EQ(m, (nn::IndexVec{1, 0, 2, -1}));
}

TEST(EpochPlan, RatioCoversAndDeterministic) {
  const EpochPlan a = plan_epoch(30, 10, 0.25, 7, 0, 4, 0, true);
  EXPECT_EQ(a.order.size(), 40u);  // 30 real + 10 synthetic = 25 %
  EXPECT_EQ(a.steps, 10);
  std::set<int> real;
  int synth = 0;
  for (int i : a.order) (i < 30 ? real.insert(i), 0 : ++synth);
  EXPECT_EQ(real.size(), 30u);
  EXPECT_EQ(synth, 10);
  EXPECT_EQ(plan_epoch(30, 10, 0.25, 7, 0, 4, 0, true).order, a.order);
  EXPECT_NE(plan_epoch(30, 10, 0.25, 7, 1, 4, 0, true).order, a.order);
  const EpochPlan b = plan_epoch(5, 0, 0, 7, 0, 2, 0, true);
  EXPECT_EQ(b.steps, 2);
  EXPECT_EQ(b.order.size(), 4u);
  EXPECT_EQ(plan_epoch(5, 0, 0, 7, 0, 2, 0, false).steps, 3);
  const EpochPlan c = plan_epoch(5, 0, 0, 7, 0, 4, 6, true);  // fixed steps: cycles the data
  EXPECT_EQ(c.steps, 6);
  EXPECT_EQ(c.order.size(), 24u);
  const EpochPlan s = plan_epoch(0, 6, 0.5, 7, 0, 2, 0, true);  // synthetic only
  EXPECT_EQ(s.order.size(), 6u);
}

}  // namespace
}  // namespace autorig::train
