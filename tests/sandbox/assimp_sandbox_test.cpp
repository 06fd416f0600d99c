// The assimp sandbox (sandbox/assimp_sandbox.h): rig-import reads a skinned FBX exactly as the
// in-process importer does and converts an OBJ to the same GLB; the PLY that hangs assimp
// and the COLLADA file it aborts on (found by fuzz_assimp) cost a killed child, not a
// thread or the process, whether a request, a dataset being loaded or a conversion meets
// them; errors keep their code; a missing helper refuses.
#include "sandbox/assimp_sandbox.h"

#include "core/mesh/assimp_gltf.h"
#include "core/mesh/import.h"
#include "core/mesh/self_contained.h"
#include "core/train/dataset.h"
#include "tests/mesh/gltf_test_builder.h"

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/scene.h>
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace autorig::sandbox {
namespace {

SandboxLimits sandbox(std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) {
  SandboxLimits s;
  s.helper = default_import_helper();
  s.timeout = timeout;
  return s;
}

std::string fixture(const std::string& name) {
  std::ifstream in(std::string(AUTORIG_FIXTURE_DIR) + "/hostile/" + name, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// A fresh directory of files, removed at the end of the test.
class TempDir {
 public:
  TempDir() : path_(std::filesystem::temp_directory_path() / ("autorig-sandbox-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string write(const std::string& name, const std::string& bytes) const {
    const std::string p = (path_ / name).string();
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
  }
  std::string path() const { return path_.string(); }

 private:
  std::filesystem::path path_;
};

constexpr const char* kQuadObj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";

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

TEST(AssimpSandbox, ConvertsAnObjToTheGlbTheInProcessConverterWrites) {
  const TempDir dir;
  const std::string obj = dir.write("quad.obj", kQuadObj);
  auto here = mesh::assimp_to_glb(obj);
  auto there = convert_in_sandbox(obj, mesh::ImportLimits{}, sandbox());
  ASSERT_TRUE(here.ok()) << here.status();
  ASSERT_TRUE(there.ok()) << there.status();
  EXPECT_EQ(there->glb, here->glb);
  EXPECT_EQ(there->warnings, here->warnings);
  // read_self_contained takes the sandbox's converter from the limits.
  auto contained = mesh::read_self_contained(obj, sandboxed(mesh::ImportLimits{}, sandbox()));
  ASSERT_TRUE(contained.ok()) << contained.status();
  EXPECT_EQ(contained->format_hint, "glb");
  EXPECT_EQ(contained->bytes, here->glb);
}

TEST(AssimpSandbox, AConversionThatAbortsCostsTheChild) {
  const TempDir dir;
  const std::string dae = dir.write("abort.dae", fixture("assimp_abort.dae"));
  auto r = convert_in_sandbox(dae, mesh::ImportLimits{}, sandbox());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
  EXPECT_NE(r.status().message().find("signal 6"), std::string::npos) << r.status();
  // As a file to send or rig: its bytes as they are, with the reason (a warning, not a crash).
  auto contained = mesh::read_self_contained(dae, sandboxed(mesh::ImportLimits{}, sandbox()));
  ASSERT_TRUE(contained.ok()) << contained.status();
  EXPECT_EQ(contained->format_hint, "dae");
  ASSERT_FALSE(contained->warnings.empty());
  EXPECT_NE(contained->warnings[0].find("signal 6"), std::string::npos) << contained->warnings[0];
}

// A training dataset with the two hostile files: loading it through the sandbox skips both
// with their reasons (in process the COLLADA file would end this test, the PLY never return).
TEST(AssimpSandbox, ADatasetsHostileFilesAreSkippedWithTheirReasons) {
  const TempDir dir;
  dir.write("abort.dae", fixture("assimp_abort.dae"));
  // A PLY cannot carry a rig, so a directory's listing leaves it out; named, it is read.
  const std::string ply = dir.write("hang.ply", fixture("assimp_hang.ply"));
  train::DataConfig config;
  config.paths = {dir.path(), ply};
  config.synthetic_train = 1;
  config.synthetic_cells_per_height = 30;
  config.synthetic_min_vertices = config.synthetic_max_vertices = 0;
  auto data = train::load_dataset(config, nullptr, sandboxed(mesh::ImportLimits{}, sandbox(std::chrono::milliseconds(500))));
  ASSERT_TRUE(data.ok()) << data.status();
  EXPECT_EQ(data->real_train + data->real_validation, 0);
  ASSERT_EQ(data->warnings.size(), 2u) << (data->warnings.empty() ? "" : data->warnings[0]);
  std::string all;
  for (const std::string& w : data->warnings) all += w + "\n";
  EXPECT_NE(all.find("abort.dae"), std::string::npos) << all;
  EXPECT_NE(all.find("signal 6"), std::string::npos) << all;
  EXPECT_NE(all.find("hang.ply"), std::string::npos) << all;
  EXPECT_NE(all.find("import_timeout_ms"), std::string::npos) << all;
}

TEST(AssimpSandbox, ThePackedGlbAnswerRoundTripsAndRejectsABadLength) {
  const mesh::PackedGlb packed{std::string("glTF\0\n\x02", 7), {"one", "two"}};
  auto back = decode_packed_glb(encode_packed_glb(packed));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->glb, packed.glb);
  EXPECT_EQ(back->warnings, packed.warnings);
  EXPECT_FALSE(decode_packed_glb("99\nshort").ok());
  EXPECT_FALSE(decode_packed_glb("no length").ok());
}

}  // namespace
}  // namespace autorig::sandbox
