// The user's asset kept intact, end to end (issue 14): an untouched avatar of
// ../shared/data/originals sent through rigctl predict to the real rig-server and workers
// comes back as its own scene — the same meshes, materials, images (plus PNG fallbacks of
// its WebP textures, asked for), morph targets — that headless Blender (Debian's 3.4)
// imports with textures, a 22-bone armature, 22 vertex groups per mesh, its shape keys, and
// that deforms when a bone turns.  A .gltf with an external .bin (the KayKit mannequin) is
// packed by the client and rigged the same way; asked for a .vrm, the humanoid table names
// the 22 joints.
#include "tests/integration/live_service.h"

#include "client/service_client.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace autorig::itest {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json glb_json(const std::string& path) {
  const std::string bytes = client::read_file_bytes(path);
  if (bytes.substr(0, 4) != "glTF") return json::parse(bytes);
  std::uint32_t len = 0;
  std::memcpy(&len, bytes.data() + 12, 4);
  return json::parse(bytes.substr(20, len));
}

// The RESULT line of a Blender script run headless.
json blender_result(const char* script, const std::vector<std::string>& args) {
  std::vector<std::string> argv = {"blender", "-b", "--factory-startup", "--python", script, "--"};
  argv.insert(argv.end(), args.begin(), args.end());
  std::string out;
  const int code = run_command(argv, &out, 600);
  EXPECT_EQ(code, 0) << out;
  const auto at = out.find("RESULT ");
  if (at == std::string::npos) {
    ADD_FAILURE() << "no RESULT from Blender:\n" << out;
    return json::object();
  }
  return json::parse(out.substr(at + 7, out.find('\n', at) - at - 7));
}

json blender_inspect(const std::vector<std::string>& args) { return blender_result(AUTORIG_BLENDER_INSPECT, args); }

class RiggedAssetE2E : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    service_ = new LiveService(LiveServiceOptions{.ranks = 1, .server_flags = {}, .tokens = {}, .name = "asset"});
    service_->start();
  }
  static void TearDownTestSuite() {
    delete service_;
    service_ = nullptr;
  }
  static std::string predict(const std::string& in, const std::string& out, std::vector<std::string> extra = {}) {
    std::vector<std::string> argv = {rigctl_binary(), "predict", in, "-o", out, "--server", service_->address()};
    argv.insert(argv.end(), extra.begin(), extra.end());
    std::string stdout_text;
    EXPECT_EQ(run_command(argv, &stdout_text), 0) << stdout_text << "\n" << service_->logs_tail();
    return stdout_text;
  }
  static LiveService* service_;
};

LiveService* RiggedAssetE2E::service_ = nullptr;

TEST_F(RiggedAssetE2E, UntouchedAvatarComesBackWholeAndOpensInBlender) {
  const fs::path in = fs::path(AUTORIG_SHARED_DATA_DIR) / "originals" / "AIAN_F_1_Busi.glb";
  ASSERT_TRUE(fs::exists(in)) << in;
  const fs::path out = fs::path(service_->data_dir()) / "aian.glb";
  predict(in.string(), out.string(), {"--png-textures"});
  const json a = glb_json(in.string()), b = glb_json(out.string());
  ASSERT_EQ(b["meshes"].size(), a["meshes"].size());
  for (std::size_t m = 0; m < a["meshes"].size(); ++m) EXPECT_EQ(b["meshes"][m]["name"], a["meshes"][m]["name"]);
  EXPECT_EQ(b["materials"], a["materials"]);
  ASSERT_EQ(b["images"].size(), 2 * a["images"].size()) << "each WebP image and its PNG fallback";
  for (std::size_t i = 0; i < a["images"].size(); ++i) EXPECT_EQ(b["images"][i], a["images"][i]);

  const json blender = blender_inspect({out.string(), "leftUpperArm", "45"});
  ASSERT_EQ(blender["meshes"].size(), a["meshes"].size());
  std::size_t shape_keys = 0;
  for (const json& m : blender["meshes"]) {
    EXPECT_EQ(m["groups"].size(), 22u) << m["name"];
    EXPECT_EQ(m["uv_layers"], 1) << m["name"];
    EXPECT_EQ(m["modifiers"], json({"ARMATURE"})) << m["name"];
    if (m["shape_keys"].get<int>() > 0) shape_keys += m["shape_keys"].get<std::size_t>() - 1;  // less the basis
  }
  EXPECT_EQ(shape_keys, 96u) << "the face's and the teeth's morph targets";
  ASSERT_EQ(blender["armatures"].size(), 1u);
  EXPECT_EQ(blender["armatures"][0]["bones"].size(), 22u);
  ASSERT_EQ(blender["images"].size(), a["images"].size());
  for (const json& im : blender["images"]) {
    EXPECT_EQ(im["size"], json({2048, 2048})) << im["name"] << ": the texture's pixels loaded";
    EXPECT_TRUE(im["packed"].get<bool>());
  }
  const double body = blender["moved"]["H_DDS_HighRes"].get<double>(), hair = blender["moved"]["h_wig"].get<double>();
  EXPECT_GT(body, 0.05) << "the body follows the arm";
  // The wig's ends lie on the shoulders, where a point cloud cannot tell hair from shoulder:
  // a few of them take some arm weight (docs/model-card.md, known limits), the rest none.
  EXPECT_LT(hair, 0.1 * body) << "the hair hardly follows the arm";
}

TEST_F(RiggedAssetE2E, GltfWithExternalFilesIsPackedAndRigged) {
  const fs::path in = fs::path(AUTORIG_SHARED_DATA_DIR) / "kaykit-manny" / "manny_med_mod.gltf";
  ASSERT_TRUE(fs::exists(in)) << in;
  const fs::path out = fs::path(service_->data_dir()) / "manny.glb";
  predict(in.string(), out.string());
  const json a = glb_json(in.string()), b = glb_json(out.string());
  ASSERT_EQ(b["meshes"].size(), a["meshes"].size());
  EXPECT_EQ(b["materials"], a["materials"]);
  EXPECT_EQ(b["buffers"].size(), 1u);
  EXPECT_FALSE(b["buffers"][0].contains("uri")) << "the .bin is inside the GLB";
  const json blender = blender_inspect({out.string()});
  EXPECT_EQ(blender["meshes"].size(), a["meshes"].size());
  ASSERT_EQ(blender["armatures"].size(), 1u);
  EXPECT_EQ(blender["armatures"][0]["bones"].size(), 22u);
}

TEST_F(RiggedAssetE2E, VrmOnRequestNamesTheJointsAndOpensInBlender) {
  const fs::path in = fs::path(AUTORIG_SHARED_DATA_DIR) / "kaykit-manny" / "manny_med_mod.gltf";
  const fs::path out = fs::path(service_->data_dir()) / "manny.vrm";
  predict(in.string(), out.string());
  const json b = glb_json(out.string());
  const json& vrm = b["extensions"]["VRMC_vrm"];
  EXPECT_EQ(vrm["specVersion"], "1.0");
  ASSERT_EQ(vrm["humanoid"]["humanBones"].size(), 22u);
  const int hips = vrm["humanoid"]["humanBones"]["hips"]["node"].get<int>();
  EXPECT_EQ(b["nodes"][static_cast<std::size_t>(hips)]["name"], "hips");
  const json blender = blender_inspect({out.string()});
  ASSERT_EQ(blender["armatures"].size(), 1u);
  EXPECT_EQ(blender["armatures"][0]["bones"].size(), 22u);
}

TEST_F(RiggedAssetE2E, FbxOutOpensInBlenderWithTheRig) {
  const fs::path in = fs::path(AUTORIG_SHARED_DATA_DIR) / "kaykit-manny" / "manny_med_mod.gltf";
  const fs::path out = fs::path(service_->data_dir()) / "manny.fbx";
  predict(in.string(), out.string());
  const json blender = blender_inspect({out.string(), "leftUpperArm", "45"});
  ASSERT_EQ(blender["armatures"].size(), 1u);
  EXPECT_EQ(blender["armatures"][0]["bones"].size(), 22u);
  ASSERT_EQ(blender["meshes"].size(), 1u);
  EXPECT_EQ(blender["meshes"][0]["vertices"], 6578);
  EXPECT_EQ(blender["meshes"][0]["groups"].size(), 22u);
  EXPECT_GT(blender["moved"]["body"].get<double>(), 0.0);
}

TEST_F(RiggedAssetE2E, ObjWithMtlAndTextureKeepsItsMaterial) {
  const fs::path dir = fs::path(service_->data_dir()) / "obj";
  fs::create_directories(dir / "tex");
  const std::string png = "\x89PNG\r\n\x1a\n-pixels-";
  std::ofstream(dir / "tex" / "skin.png", std::ios::binary) << png;
  std::ofstream(dir / "box.mtl") << "newmtl skin\nKd 0.8 0.6 0.5\nmap_Kd tex/skin.png\n";
  std::ofstream(dir / "box.obj") << "mtllib box.mtl\nusemtl skin\n" << box_obj();
  const fs::path out = dir / "box.glb";
  predict((dir / "box.obj").string(), out.string());
  const json b = glb_json(out.string());
  bool textured = false;
  for (const json& m : b["materials"])
    textured |= m.value("name", "") == "skin" && m["pbrMetallicRoughness"].contains("baseColorTexture");
  EXPECT_TRUE(textured) << b["materials"];
  ASSERT_EQ(b["images"].size(), 1u);
  EXPECT_TRUE(b["images"][0].contains("bufferView")) << "the texture travelled inside the file";
  EXPECT_TRUE(b["meshes"][0]["primitives"][0]["attributes"].contains("JOINTS_0"));
}

// The Blender add-on (client/blender), installed from its zip into headless Blender, rigs
// a user's object through the live server: an armature parented to that object, 22 vertex
// groups, an Armature modifier after the user's own; materials, UVs, placement untouched;
// the mesh follows a turned bone.
TEST_F(RiggedAssetE2E, BlenderAddonRigsTheUsersOwnObject) {
  const fs::path mesh = fs::path(AUTORIG_SHARED_DATA_DIR) / "kaykit-manny" / "manny_med_mod.gltf";
  ASSERT_TRUE(fs::exists(mesh)) << mesh;
  const json r = blender_result(AUTORIG_BLENDER_ADDON_CHECK, {AUTORIG_BLENDER_ADDON_ZIP, service_->address(), mesh.string()});
  ASSERT_EQ(r["operator"], json({"FINISHED"})) << r.dump();
  EXPECT_EQ(r["armature"]["parent"], r["body"]);
  EXPECT_EQ(r["armature"]["bones"].size(), 22u);
  EXPECT_EQ(r["groups"], r["armature"]["bones"]) << "one vertex group per bone";
  EXPECT_EQ(r["modifiers"], json({"WEIGHTED_NORMAL", "ARMATURE"}));
  EXPECT_EQ(r["before"], r["after"]) << "materials, UVs, shape keys, placement untouched";
  EXPECT_GT(r["moved"].get<double>(), 0.05 * r["extent"].get<double>()) << "the arm follows its bone";
}

}  // namespace
}  // namespace autorig::itest
