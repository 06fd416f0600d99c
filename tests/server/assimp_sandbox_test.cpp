// The assimp sandbox (server/assimp_sandbox.h): rig-import reads a skinned FBX exactly as the
// in-process importer does; the PLY that hangs assimp (found by fuzz_assimp) costs the
// server a killed child, not a thread; errors keep their code; a missing helper refuses.
#include "server/assimp_sandbox.h"

#include "core/mesh/import.h"
#include "tests/mesh/gltf_test_builder.h"

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/scene.h>
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <sstream>

namespace autorig::server {
namespace {

SandboxLimits sandbox(std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) {
  SandboxLimits s;
  s.helper = default_import_helper();
  s.timeout = timeout;
  return s;
}

std::string skinned_fbx() {
  mesh::testing::GltfBuilder g = mesh::testing::skinned_quad();
  g.j["nodes"][2].erase("scale");
  const std::string glb = g.glb();
  Assimp::Importer in;
  const aiScene* scene = in.ReadFileFromMemory(glb.data(), glb.size(), 0, "glb");
  if (scene == nullptr) return {};
  Assimp::Exporter out;
  const aiExportDataBlob* blob = out.ExportToBlob(scene, "fbxa");
  return blob == nullptr ? std::string() : std::string(static_cast<const char*>(blob->data), blob->size);
}

TEST(AssimpSandbox, ReadsASkinnedFbxAsTheInProcessImporterDoes) {
  ASSERT_FALSE(default_import_helper().empty()) << "rig-import was not built";
  const std::string fbx = skinned_fbx();
  ASSERT_FALSE(fbx.empty());
  auto here = mesh::import_asset_bytes(fbx, "fbx", mesh::ImportLimits{}, "quad.fbx");
  auto there = mesh::import_asset_bytes(fbx, "fbx", sandboxed(mesh::ImportLimits{}, sandbox()), "quad.fbx");
  ASSERT_TRUE(here.ok()) << here.status();
  ASSERT_TRUE(there.ok()) << there.status();
  EXPECT_EQ(there->vertices, here->vertices);
  EXPECT_EQ(there->faces, here->faces);
  EXPECT_EQ(there->skin, here->skin);
  ASSERT_EQ(there->bones.size(), here->bones.size());
  for (std::size_t b = 0; b < here->bones.size(); ++b) {
    EXPECT_EQ(there->bones[b].name, here->bones[b].name);
    EXPECT_EQ(there->bones[b].parent, here->bones[b].parent);
    EXPECT_EQ(there->bones[b].bind_world, here->bones[b].bind_world);
  }
  EXPECT_EQ(there->format, "fbx");
  EXPECT_TRUE(there->rigged());
}

TEST(AssimpSandbox, AHangingFileIsKilledAtTheTimeout) {
  std::ifstream in(std::string(AUTORIG_FIXTURE_DIR) + "/hostile/assimp_hang.ply", std::ios::binary);
  std::stringstream ply;
  ply << in.rdbuf();
  ASSERT_GT(ply.str().size(), 100u);
  const auto begin = std::chrono::steady_clock::now();
  auto r = import_in_sandbox(ply.str(), "ply", "hang.ply", mesh::ImportLimits{}, sandbox(std::chrono::milliseconds(300)));
  const auto took = std::chrono::steady_clock::now() - begin;
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDeadlineExceeded) << r.status();
  EXPECT_NE(r.status().message().find("import_timeout_ms"), std::string::npos);
  EXPECT_LT(took, std::chrono::milliseconds(3000));
}

// A COLLADA file on which assimp calls abort() (found by fuzz_assimp in CI): in process it
// would end rig-server; in the sandbox it is one INVALID_ARGUMENT.
TEST(AssimpSandbox, AnImporterThatAbortsCostsTheChildNotTheServer) {
  std::ifstream in(std::string(AUTORIG_FIXTURE_DIR) + "/hostile/assimp_abort.dae", std::ios::binary);
  std::stringstream dae;
  dae << in.rdbuf();
  ASSERT_GT(dae.str().size(), 1000u);
  auto r = import_in_sandbox(dae.str(), "dae", "abort.dae", mesh::ImportLimits{}, sandbox());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
  EXPECT_NE(r.status().message().find("signal 6"), std::string::npos) << r.status();
}

TEST(AssimpSandbox, ImporterErrorsKeepTheirCodeAndAMissingHelperRefuses) {
  auto bad = import_in_sandbox("Kaydara FBX Binary  \0garbage", "fbx", "bad.fbx", mesh::ImportLimits{}, sandbox());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument) << bad.status();
  EXPECT_NE(bad.status().message().find("bad.fbx"), std::string::npos) << bad.status();
  SandboxLimits none;
  auto refused = import_in_sandbox("solid x\nendsolid x\n", "stl", "x.stl", mesh::ImportLimits{}, none);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kUnimplemented);
}

}  // namespace
}  // namespace autorig::server
