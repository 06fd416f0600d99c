// Integration: FBX out (core/mesh/fbx_export.h) read by headless Blender (Debian's 3.4):
// one armature of 22 bones, 22 vertex groups, and the mesh deforms as this project's LBS
// does — a turned upper arm moves every vertex where Σ w_j · G_j · v puts it, G_j the
// rotation about the arm's head for the arm's joints and the identity for the others
// (tests/integration/blender_fbx_pose.py maps Blender's axes and units back).  Plus the
// NULL-record repair on its own, which needs no Blender.
#include "core/io/npy.h"
#include "core/mesh/fbx_export.h"
#include "core/mesh/glb_export.h"
#include "core/mesh/skin_influences.h"
#include "tests/mesh/export_checks.h"
#include "tests/mesh/export_fixture.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sys/wait.h>
#include <unistd.h>

namespace autorig::mesh {
namespace {

namespace fs = std::filesystem;
const auto run = export_checks::run_shell;


std::uint64_t u64(const std::string& b, std::size_t at) {
  std::uint64_t v = 0;
  std::memcpy(&v, b.data() + at, 8);
  return v;
}

TEST(FbxExport, NestedListsEndWithANullRecord) {
  const auto ch = testing_fixture::character();
  auto glb = export_glb(ch.asset, ch.rig);
  ASSERT_TRUE(glb.ok()) << glb.status();
  auto fbx = glb_to_fbx(glb->glb, "test");
  ASSERT_TRUE(fbx.ok()) << fbx.status();
  // The first top-level node (FBXHeaderExtension) has children: its last 25 bytes are zero.
  const std::uint64_t end = u64(*fbx, 27);
  ASSERT_GT(end, 27u + 25u);
  EXPECT_EQ(fbx->substr(end - 25, 25), std::string(25, '\0'));
  auto again = close_fbx_node_lists(*fbx);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(*again, *fbx) << "closing closed lists changes nothing";
  EXPECT_EQ(close_fbx_node_lists("not an fbx").status().code(), absl::StatusCode::kInvalidArgument);
  std::string cut = fbx->substr(0, 300);
  EXPECT_EQ(close_fbx_node_lists(cut).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(FbxBlender, DeformsAsOurLbs) {
  ASSERT_EQ(run("command -v blender").first, 0) << "blender is not installed (deploy/install-deps.sh)";
  const auto ch = testing_fixture::character(6);
  auto glb = export_glb(ch.asset, ch.rig);
  ASSERT_TRUE(glb.ok()) << glb.status();
  auto fbx = glb_to_fbx(glb->glb, "test");
  ASSERT_TRUE(fbx.ok()) << fbx.status();
  const fs::path dir = fs::temp_directory_path() / ("autorig_fbx_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "rig.fbx", std::ios::binary) << *fbx;
  const auto V = ch.asset.vertex_count();
  ASSERT_TRUE(io::save_npy((dir / "rest.npy").string(), ch.asset.vertices.data(), {V, 3}).ok());

  const Eigen::Vector3f axis(0, 0, 1);
  const float degrees = 45;
  const auto [rc, out] = run("blender -b --factory-startup --python " AUTORIG_SOURCE_DIR
                             "/tests/integration/blender_fbx_pose.py -- " + (dir / "rig.fbx").string() + " " +
                             (dir / "rest.npy").string() + " leftUpperArm 0 0 1 45 " + (dir / "posed.npy").string());
  ASSERT_EQ(rc, 0) << out;
  const auto at = out.find("RESULT ");
  ASSERT_NE(at, std::string::npos) << out;
  const auto r = nlohmann::json::parse(out.substr(at + 7, out.find('\n', at) - at - 7));
  EXPECT_EQ(r["armatures"], 1);
  EXPECT_EQ(r["bones"], 22);
  EXPECT_EQ(r["groups"], 22);
  const float size = (ch.asset.vertices.rowwise().maxCoeff() - ch.asset.vertices.rowwise().minCoeff()).maxCoeff();
  EXPECT_LT(r["residual"].get<double>(), 1e-4 * size) << "Blender's rest vertices are ours up to axes and units";

  auto posed = io::load_npy((dir / "posed.npy").string());
  ASSERT_TRUE(posed.ok()) << posed.status();
  const std::vector<float> p = posed->to_float(io::NpyOrder::kC);
  ASSERT_EQ(static_cast<std::int64_t>(p.size()), 3 * V);
  const Eigen::Map<const Matrix3Xf> blender(p.data(), 3, V);

  // Our LBS with the weights the file holds (top 4): the arm chain turns about its head.
  auto inf = top_influences(ch.rig.skin, 4, ch.asset.vertices, ch.rig.joints);
  ASSERT_TRUE(inf.ok());
  const Eigen::Vector3f head = ch.rig.joints.col(rig::kLUpperArm);
  const Eigen::Matrix3f R = Eigen::AngleAxisf(degrees * static_cast<float>(M_PI) / 180, axis).toRotationMatrix();
  std::array<bool, rig::kNumJoints> turned{};
  for (int j = 0; j < rig::kNumJoints; ++j)
    for (int k = j; k >= 0; k = rig::kParents[static_cast<std::size_t>(k)]) turned[j] = turned[j] || k == rig::kLUpperArm;
  float worst = 0, moved = 0;
  for (std::int64_t v = 0; v < V; ++v) {
    Eigen::Vector3f expected = Eigen::Vector3f::Zero();
    const Eigen::Vector3f x = ch.asset.vertices.col(v);
    for (int s = 0; s < 4; ++s)
      expected += inf->weight(v, s) * (turned[inf->joint(v, s)] ? Eigen::Vector3f(R * (x - head) + head) : x);
    worst = std::max(worst, (blender.col(v) - expected).norm());
    moved = std::max(moved, (expected - x).norm());
  }
  EXPECT_GT(moved, 0.1f * size) << "the pose moves the arm";
  EXPECT_LT(worst, 1e-3f * size) << "Blender deforms as our LBS (moved up to " << moved << ")";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace autorig::mesh
