// `rigctl eval` on a tiny generated directory: known metric values, JSON and table output,
// and precise errors.
#include "client/eval_command.h"

#include "core/io/npy.h"
#include "core/mesh/import.h"
#include "core/mesh/normalize.h"
#include "core/nn/rng.h"
#include "core/rig/map_rig.h"
#include "core/rig/skeleton.h"

#include "tests/shared_data.h"
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

namespace autorig::client {
namespace {

namespace fs = std::filesystem;
using Points = Eigen::Matrix<float, 3, Eigen::Dynamic>;

constexpr Eigen::Index kV = 44;

// 3 × K column-major = (K, 3) C order: the npy layout of joints and vertices; J × V is (V, J).
void save(const fs::path& path, const Eigen::MatrixXf& m) {
  ASSERT_TRUE(io::save_npy(path.string(), m.data(), {m.cols(), m.rows()}).ok()) << path;
}

Eigen::MatrixXf humanoid_joints() {  // in the normalized cube, joints ≥ 0.06 apart
  Eigen::MatrixXf j(3, 22);
  j << 0, 0, 0, 0, 0, 0, .06f, .16f, .40f, .62f, -.06f, -.16f, -.40f, -.62f, .10f, .10f, .10f, .10f,
      -.10f, -.10f, -.10f, -.10f,  //
      0, .12f, .24f, .36f, .48f, .58f, .42f, .42f, .42f, .42f, .42f, .42f, .42f, .42f, -.04f, -.48f,
      -.90f, -.96f, -.04f, -.48f, -.90f, -.96f,  //
      0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, .12f, 0, 0, 0, .12f;
  return j;
}

class EvalCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ =
        fs::temp_directory_path() /
        ("autorig_eval_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
         "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    // Ground truth in "studio units": the cube scaled by 50 and moved; the vertices'
    // bounding box is [−1, 1] × [−0.9, 0.9]² before that, so the normalization maps back.
    nn::Rng rng(1);
    Points cube(3, kV);
    for (Eigen::Index i = 0; i < kV; ++i)
      for (int c = 0; c < 3; ++c) cube(c, i) = static_cast<float>(rng.uniform(-0.9, 0.9));
    cube.col(0) << -1, -0.9f, -0.9f;  // a bounding box symmetric about 0
    cube.col(1) << 1, 0.9f, 0.9f;
    const auto to_units = [](const Eigen::MatrixXf& p) {
      return Eigen::MatrixXf((p * 50.0f).colwise() + Eigen::Vector3f(10, 100, -20));
    };
    gt_vertices_ = cube;
    skin_ = Eigen::MatrixXf::Zero(22, kV);
    for (Eigen::Index v = 0; v < kV; ++v) skin_(v % 22, v) = 1;
    for (const char* id : {"alice", "bob"}) {
      const fs::path g = root_ / "gt" / id;
      fs::create_directories(g);
      save(g / "vertices.npy", to_units(cube));
      save(g / "gt_skeleton.npy", to_units(humanoid_joints()));
      save(g / "gt_skin.npy", skin_);
    }
    // alice: a perfect prediction (in the cube).  bob: joints shifted by |d| = 0.01 and
    // vertex 3 moved wholly from joint 3 to joint 0.
    write_prediction("alice", humanoid_joints(), skin_);
    Eigen::MatrixXf wrong = skin_;
    wrong.col(3).setZero();
    wrong(0, 3) = 1;
    write_prediction("bob", humanoid_joints().colwise() + Eigen::Vector3f(0.006f, -0.008f, 0),
                     wrong);
  }
  void TearDown() override { fs::remove_all(root_); }

  void write_prediction(const std::string& id, const Eigen::MatrixXf& joints,
                        const Eigen::MatrixXf& skin) {
    const fs::path p = root_ / "pred" / id;
    fs::create_directories(p);
    save(p / "predict_skeleton.npy", joints);
    save(p / "predict_skin.npy", skin);
    save(p / "transformed_vertices.npy", gt_vertices_);
  }

  std::vector<std::string> args(bool json = true) const {
    std::vector<std::string> a = {"--gt", (root_ / "gt").string(), "--pred",
                                  (root_ / "pred").string()};
    if (json) a.push_back("--json");
    return a;
  }

  fs::path root_;
  Points gt_vertices_;
  Eigen::MatrixXf skin_;
};

TEST_F(EvalCommand, JsonHoldsKnownMetrics) {
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(run_eval(args()), 0);
  const auto out = nlohmann::json::parse(::testing::internal::GetCapturedStdout());
  ASSERT_EQ(out["count"], 2);
  const auto& alice = out["items"][0];
  const auto& bob = out["items"][1];
  EXPECT_EQ(alice["id"], "alice");
  EXPECT_EQ(alice["vertices"], kV);
  for (const char* m : {"j2j", "cd_j2b", "cd_b2b", "skin_l1"})
    EXPECT_NEAR(alice[m].get<double>(), 0, 1e-6) << m;
  EXPECT_NEAR(alice["vertex_loss"].get<double>(), 0, 1e-6);
  EXPECT_EQ(alice["skin_precision"], 1.0);
  EXPECT_EQ(alice["skin_recall"], 1.0);
  EXPECT_FALSE(alice.contains("warnings"));
  EXPECT_NEAR(bob["j2j"].get<double>(), 0.005, 1e-6);  // |d| / 2
  EXPECT_NEAR(bob["skin_l1"].get<double>(), 2.0 / (22 * kV), 1e-9);
  EXPECT_GT(bob["vertex_loss"].get<double>(), 0);
  EXPECT_NEAR(bob["skin_precision"].get<double>(), (kV - 1.0) / kV, 1e-12);
  const auto& mean = out["mean"];
  for (const char* m :
       {"j2j", "skin_l1", "vertex_loss", "cd_j2b", "cd_b2b", "skin_precision", "skin_recall"})
    EXPECT_NEAR(mean[m].get<double>(), (alice[m].get<double>() + bob[m].get<double>()) / 2, 1e-12)
        << m;
  EXPECT_EQ(out["config"]["poses"], 8);
  EXPECT_EQ(out["config"]["angle_deg"], 30.0);
}

TEST_F(EvalCommand, TablePrintsEveryIdAndTheMean) {
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(run_eval(args(false)), 0);
  const std::string out = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(out.find("alice"), std::string::npos);
  EXPECT_NE(out.find("bob"), std::string::npos);
  EXPECT_NE(out.find("mean (2)"), std::string::npos);
  EXPECT_NE(out.find("vertex_loss"), std::string::npos);
}

TEST_F(EvalCommand, PredictionInOriginalUnits) {
  // The same perfect joints in studio units, with --pred-space original.
  write_prediction("alice", (humanoid_joints() * 50.0f).colwise() + Eigen::Vector3f(10, 100, -20),
                   skin_);
  auto a = args();
  a.insert(a.end(), {"--pred-space", "original"});
  const auto out = evaluate_directories(parse_eval_args(a));
  EXPECT_NEAR(out["items"][0]["j2j"].get<double>(), 0, 1e-6);
}

TEST_F(EvalCommand, VerticesInTheWrongSpaceAreFlagged) {
  gt_vertices_ *= 2.0f;
  write_prediction("alice", humanoid_joints(), skin_);
  const auto out = evaluate_directories(parse_eval_args(args()));
  ASSERT_TRUE(out["items"][0].contains("warnings"));
}

TEST_F(EvalCommand, MissingOrBadPredictionsAreNamed) {
  fs::remove_all(root_ / "pred" / "bob");
  try {
    evaluate_directories(parse_eval_args(args()));
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bob"), std::string::npos) << e.what();
  }
  write_prediction("bob", humanoid_joints(), skin_.leftCols(kV - 1));  // one vertex short
  try {
    evaluate_directories(parse_eval_args(args()));
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bob: "), std::string::npos) << what;
    EXPECT_NE(what.find("43"), std::string::npos) << what;
  }
}

TEST(EvalRiggedFiles, AVrmAvatarAgainstItsOwnRig) {
  // Ground truth given as a rigged file: imported and mapped to the 22 joints; the
  // prediction is that same rig in the cube, so every distance is 0.
  const fs::path glb = fs::path(AUTORIG_SHARED_DATA_DIR) / "valid" / "AIAN_F_1_Busi.glb";
  if (!fs::exists(glb)) AUTORIG_SKIP_WITHOUT_DATA() << "no shared data at " << glb;
  const fs::path root = fs::temp_directory_path() / "autorig_eval_test_rigged";
  fs::remove_all(root);
  fs::create_directories(root / "gt");
  fs::create_directories(root / "pred" / "avatar");
  fs::copy_file(glb, root / "gt" / "avatar.glb");
  auto asset = mesh::import_asset(glb.string());
  ASSERT_TRUE(asset.ok()) << asset.status();
  rig::StandardRig r = rig::map_to_standard(*asset);
  ASSERT_TRUE(r.missing.empty());
  mesh::normalize(*asset, &r);  // vertices and joints into the cube
  save(root / "pred" / "avatar" / "predict_skeleton.npy", r.joints);
  save(root / "pred" / "avatar" / "predict_skin.npy", r.skin);
  const EvalConfig c =
      parse_eval_args({"--gt", (root / "gt").string(), "--pred", (root / "pred").string()});
  const auto out = evaluate_directories(c);
  ASSERT_EQ(out["count"], 1);
  const auto& item = out["items"][0];
  EXPECT_EQ(item["id"], "avatar");
  EXPECT_EQ(item["vertices"], asset->vertex_count());
  EXPECT_NEAR(item["j2j"].get<double>(), 0, 1e-6);
  EXPECT_EQ(item["skin_l1"].get<double>(), 0);
  EXPECT_NEAR(item["vertex_loss"].get<double>(), 0, 1e-6);
  // The same id as a directory too: ambiguous.
  fs::create_directories(root / "gt" / "avatar");
  EXPECT_THROW(evaluate_directories(c), std::runtime_error);
  fs::remove_all(root);
}

TEST(EvalArgs, BadCommandLines) {
  EXPECT_THROW(parse_eval_args({"--gt", "x"}), std::invalid_argument);
  EXPECT_THROW(parse_eval_args({"--gt", "x", "--pred", "y", "--poses", "0"}),
               std::invalid_argument);
  EXPECT_THROW(parse_eval_args({"--gt", "x", "--pred", "y", "--angle", "abc"}),
               std::invalid_argument);
  EXPECT_THROW(parse_eval_args({"--gt", "x", "--pred", "y", "--seed", "-1"}),
               std::invalid_argument);
  EXPECT_THROW(parse_eval_args({"--gt", "x", "--pred", "y", "--frobnicate"}),
               std::invalid_argument);
  const EvalConfig c = parse_eval_args({"--gt", "x", "--pred", "y", "--poses", "4", "--seed", "9"});
  EXPECT_EQ(c.metrics.vertex_loss.poses, 4);
  EXPECT_EQ(c.metrics.vertex_loss.seed, 9u);
  EXPECT_THROW(evaluate_directories(parse_eval_args({"--gt", "/nonexistent", "--pred", "y"})),
               std::runtime_error);
}

}  // namespace
}  // namespace autorig::client
