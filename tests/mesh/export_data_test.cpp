// Data: a VALID avatar (../shared/data/valid, Mixamo bone names, 84 joints in one shared
// skin) imported, mapped to the 22 joints, exported as GLB, validated, and imported again:
// the 22 joints come back (by name), where they were, with the same weights (the top 4
// of each vertex, renormalized) and the same vertex positions, in the same order.
#include "core/mesh/glb_export.h"
#include "core/mesh/import.h"
#include "core/mesh/skin_influences.h"
#include "core/rig/map_rig.h"
#include "tests/mesh/export_checks.h"
#include "tests/mesh/gltf_validator.h"

#include "tests/shared_data.h"
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <unistd.h>

namespace autorig::mesh {
namespace {

using export_checks::top4;

namespace fs = std::filesystem;

std::vector<fs::path> valid_avatars() {
  std::vector<fs::path> files;
  const fs::path dir = fs::path(AUTORIG_SHARED_DATA_DIR) / "valid";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().extension() == ".glb") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}


void round_trip(const fs::path& file, JointNaming naming) {
  SCOPED_TRACE(file.string());
  auto first = import_asset(file.string());
  ASSERT_TRUE(first.ok()) << first.status();
  const rig::StandardRig r1 = rig::map_to_standard(*first);
  ASSERT_TRUE(r1.missing.empty()) << r1.missing.size() << " joints missing in the source";

  GlbExportOptions o;
  o.naming = naming;
  const fs::path out = fs::temp_directory_path() /
                       ("autorig_export_data_" + std::to_string(::getpid()) + "_" + file.stem().string() + ".glb");
  auto written = write_glb(out.string(), *first, r1, o);
  ASSERT_TRUE(written.ok()) << written.status();
  const auto v = gltfcheck::validate_glb_file(out.string());
  EXPECT_TRUE(v.ok()) << v.report();

  auto second = import_asset(out.string());
  fs::remove(out);
  ASSERT_TRUE(second.ok()) << second.status();
  ASSERT_EQ(second->bones.size(), 22u);
  const rig::StandardRig r2 = rig::map_to_standard(*second);
  EXPECT_TRUE(r2.missing.empty());
  for (int j = 0; j < rig::kNumJoints; ++j) {
    ASSERT_TRUE(r2.source_bone[static_cast<std::size_t>(j)].has_value()) << "joint " << j;
    EXPECT_EQ(*r2.source_bone[static_cast<std::size_t>(j)], export_joint_name(j, naming));
  }
  // Units and placement kept: positions relative to the character's size.
  const float size = (first->vertices.rowwise().maxCoeff() - first->vertices.rowwise().minCoeff()).maxCoeff();
  ASSERT_EQ(second->vertex_count(), first->vertex_count());
  EXPECT_LT((second->vertices - first->vertices).cwiseAbs().maxCoeff(), 1e-5f * size);
  EXPECT_EQ(second->faces, first->faces);
  EXPECT_LT((r2.joints - r1.joints).cwiseAbs().maxCoeff(), 1e-5f * size);
  EXPECT_LT((r2.skin - top4(r1, *first)).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(ExportData, ValidAvatarKeepsItsJointsAndWeights) {
  const auto files = valid_avatars();
  if (files.empty()) AUTORIG_SKIP_WITHOUT_DATA() << "no VALID avatars under " << AUTORIG_SHARED_DATA_DIR;
  round_trip(files.front(), JointNaming::kVrm);
}

TEST(ExportData, SecondAvatarWithMixamoNames) {
  const auto files = valid_avatars();
  if (files.size() < 2) AUTORIG_SKIP_WITHOUT_DATA() << "fewer than two VALID avatars";
  round_trip(files[files.size() / 2], JointNaming::kMixamo);
}

}  // namespace
}  // namespace autorig::mesh
