// Integration: exported GLBs through the Khronos glTF-Validator (npm gltf-validator, run by
// node), installed into the build tree by tests/mesh/install_gltf_validator.sh on first use.
// No errors and no warnings allowed.  Skipped when node is not installed (the VALID case
// also when ../shared/data is absent).
#include "core/mesh/glb_export.h"
#include "core/mesh/gltf_rig_export.h"
#include "core/mesh/import.h"
#include "core/rig/map_rig.h"
#include "tests/mesh/export_checks.h"
#include "tests/mesh/export_fixture.h"

#include "tests/shared_data.h"
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace autorig::mesh {
namespace {

namespace fs = std::filesystem;
const auto run = export_checks::run_shell;


class KhronosValidator : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (run("command -v node").first != 0) return;
    const auto [rc, out] = run("bash " AUTORIG_SOURCE_DIR "/tests/mesh/install_gltf_validator.sh " AUTORIG_NODE_DIR);
    installed_ = rc == 0;
    install_log_ = out;
  }
  void SetUp() override {
    if (run("command -v node").first != 0) GTEST_SKIP() << "node is not installed";
    ASSERT_TRUE(installed_) << "installing gltf-validator failed:\n" << install_log_;
  }
  // Exports, validates, and returns the validator's output (asserting it is clean).
  void expect_clean(const testing_fixture::Character& ch, const GlbExportOptions& o, const std::string& name) {
    const fs::path file = fs::temp_directory_path() / ("autorig_khronos_" + std::to_string(::getpid()) + "_" + name + ".glb");
    auto r = write_glb(file.string(), ch.asset, ch.rig, o);
    ASSERT_TRUE(r.ok()) << r.status();
    const auto [rc, out] = run("node " AUTORIG_SOURCE_DIR "/tests/mesh/khronos_validate.cjs " AUTORIG_NODE_DIR " " + file.string());
    EXPECT_EQ(rc, 0) << out;
    std::printf("%s", out.c_str());
    fs::remove(file);
  }
  static inline bool installed_ = false;
  static inline std::string install_log_;
};

TEST_F(KhronosValidator, VrmNamesFourInfluences) { expect_clean(testing_fixture::character(), {}, "vrm4"); }

TEST_F(KhronosValidator, MixamoNamesEightInfluencesShortJoints) {
  GlbExportOptions o;
  o.naming = JointNaming::kMixamo;
  o.max_influences = 8;
  o.joints_as_ushort = true;
  expect_clean(testing_fixture::character(), o, "mixamo8");
}

TEST_F(KhronosValidator, LargeMeshWithoutNormals) {
  GlbExportOptions o;
  o.compute_normals = false;
  expect_clean(testing_fixture::character(1100), o, "large");
}

// A real character: the first VALID avatar, imported and mapped to the 22 joints.
TEST_F(KhronosValidator, ValidAvatar) {
  const fs::path file = fs::path(AUTORIG_SHARED_DATA_DIR) / "valid" / "AIAN_F_1_Busi.glb";
  if (!fs::exists(file)) AUTORIG_SKIP_WITHOUT_DATA() << file << " is not there";
  auto asset = import_asset(file.string());
  ASSERT_TRUE(asset.ok()) << asset.status();
  testing_fixture::Character ch{*asset, rig::map_to_standard(*asset)};
  ASSERT_TRUE(ch.rig.missing.empty());
  expect_clean(ch, {}, "valid");
}

// The codes of the validator's messages of one severity ("[1] CODE …": 0 error, 1 warning).
std::set<std::string> codes(const std::string& report, int severity) {
  std::set<std::string> out;
  std::istringstream in(report);
  const std::string tag = "[" + std::to_string(severity) + "] ";
  for (std::string line; std::getline(in, line);)
    if (const auto at = line.find(tag); at != std::string::npos) {
      std::istringstream words(line.substr(at + tag.size()));
      std::string code;
      words >> code;
      out.insert(code);
    }
  return out;
}

// The untouched originals rigged as their own scene: no error, and no warning the input did
// not already have (its tangent-space and skinned-node-transform warnings are the user's).
TEST_F(KhronosValidator, OriginalAvatarsRiggedAsTheirOwnScene) {
  const fs::path dir = fs::path(AUTORIG_SHARED_DATA_DIR) / "originals";
  ASSERT_TRUE(fs::exists(dir)) << dir;
  int checked = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".glb") continue;
    SCOPED_TRACE(e.path().filename().string());
    std::ifstream in(e.path(), std::ios::binary);
    std::ostringstream bytes;
    bytes << in.rdbuf();
    auto asset = import_asset(e.path().string());
    ASSERT_TRUE(asset.ok()) << asset.status();
    auto scene = export_rigged_gltf(bytes.str(), std::nullopt, e.path().string(), rig::map_to_standard(*asset));
    ASSERT_TRUE(scene.ok()) << scene.status();
    const fs::path out = fs::temp_directory_path() / ("autorig_khronos_" + std::to_string(::getpid()) + "_scene.glb");
    std::ofstream(out, std::ios::binary) << scene->glb;
    const std::string validate = "node " AUTORIG_SOURCE_DIR "/tests/mesh/khronos_validate.cjs " AUTORIG_NODE_DIR " ";
    const auto [in_rc, in_report] = run(validate + e.path().string());
    const auto [out_rc, out_report] = run(validate + out.string());
    fs::remove(out);
    EXPECT_NE(out_report.find(": 0 errors,"), std::string::npos) << out_report;
    EXPECT_TRUE(codes(out_report, 0).empty()) << out_report;
    for (const std::string& code : codes(out_report, 1))
      EXPECT_TRUE(codes(in_report, 1).count(code)) << code << " is new:\n" << out_report;
    ++checked;
  }
  EXPECT_EQ(checked, 3);
}

}  // namespace
}  // namespace autorig::mesh
