// The real characters in ../shared/data (label `data`): every VALID avatar imports with
// all 22 joints mapped; the KayKit mannequin imports with its missing joints reported.
#include "core/mesh/import.h"
#include "core/rig/map_rig.h"

#include "tests/shared_data.h"
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <vector>

namespace autorig::mesh {
namespace {

namespace fs = std::filesystem;

const fs::path kData = AUTORIG_SHARED_DATA_DIR;

TEST(SharedData, EveryValidAvatarHas22Joints) {
  const fs::path dir = kData / "valid";
  if (!fs::is_directory(dir)) AUTORIG_SKIP_WITHOUT_DATA() << "shared data not found at " << dir << " (AUTORIG_SHARED_DATA_DIR)";
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".glb") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files.size(), 195u);

  double total_ms = 0, worst_ms = 0;
  for (const auto& f : files) {
    const auto t0 = std::chrono::steady_clock::now();
    auto a = import_asset(f.string());
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    total_ms += ms, worst_ms = std::max(worst_ms, ms);
    ASSERT_TRUE(a.ok()) << a.status();
    EXPECT_GE(a->parts.size(), 7u) << f;
    EXPECT_GT(a->vertex_count(), 10000) << f;
    EXPECT_TRUE(a->warnings.empty()) << f << ": " << a->warnings.front();
    const rig::StandardRig r = rig::map_to_standard(*a);
    EXPECT_TRUE(r.missing.empty()) << f << ": missing " << r.missing.front();
    EXPECT_EQ(r.source_bone[rig::kRootJoint], "Hips") << f;
    EXPECT_EQ(r.source_bone[3], "Spine2") << f;
    const Eigen::RowVectorXf sums = r.skin.colwise().sum();
    EXPECT_NEAR(sums.minCoeff(), 1.0f, 1e-5f) << f;
    EXPECT_NEAR(sums.maxCoeff(), 1.0f, 1e-5f) << f;
    // Metres, standing, left on +x: the mesh node's leftover 0.01 scale was ignored.
    const float height = a->vertices.row(1).maxCoeff() - a->vertices.row(1).minCoeff();
    EXPECT_GT(height, 1.0f) << f;
    EXPECT_LT(height, 2.5f) << f;
    EXPECT_GT(r.joints(1, 5), r.joints(1, 0)) << f << ": head above hips";
    EXPECT_GT(r.joints(0, 9), 0.0f) << f << ": left hand on +x";
  }
  std::printf("imported %zu VALID avatars: %.1f ms per file on average, %.1f ms worst\n", files.size(),
              total_ms / static_cast<double>(files.size()), worst_ms);
}

TEST(SharedData, KayKitReportsMissingJoints) {
  const fs::path file = kData / "kaykit-manny" / "manny_med_mod.gltf";
  if (!fs::exists(file)) AUTORIG_SKIP_WITHOUT_DATA() << "shared data not found at " << file << " (AUTORIG_SHARED_DATA_DIR)";
  auto a = import_asset(file.string());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->vertex_count(), 6578);
  EXPECT_EQ(a->bones.size(), 21u);
  ASSERT_FALSE(a->warnings.empty());
  EXPECT_NE(a->warnings[0].find("mannequin_texture.png"), std::string::npos);
  const rig::StandardRig r = rig::map_to_standard(*a);
  EXPECT_EQ(r.missing, (std::vector<std::string>{"upper_chest", "neck", "l_shoulder", "r_shoulder"}));
  EXPECT_EQ(r.source_bone[9], "wrist.l");
  EXPECT_EQ(r.source_bone[21], "toes.r");
  // Estimated missing joints lie between their found neighbours.
  EXPECT_GT(r.joints(1, 4), r.joints(1, 2));
  EXPECT_LT(r.joints(1, 4), r.joints(1, 5));
  EXPECT_NEAR(r.skin.colwise().sum().minCoeff(), 1.0f, 1e-5f);
  EXPECT_EQ(r.skin.row(4).sum(), 0.0f);  // no neck bone, no neck weights
}

}  // namespace
}  // namespace autorig::mesh
