// The user's own glTF scene with the rig added (core/mesh/gltf_rig_export.h), on hand-built
// files: what is not the rig stays (materials, textures, images, normals, tangents, colours,
// UVs, morph targets, node transforms); instanced meshes get their own copy; points are
// bound to the hips; a file saved posed is baked; VRM humanoid tables name the new joints;
// WebP textures get PNG fallbacks on request; a .gltf and its files pack into one GLB.
#include "core/mesh/self_contained.h"
#include "core/mesh/gltf_document.h"
#include "core/mesh/gltf_rig_export.h"
#include "core/mesh/import.h"
#include "core/mesh/skin_influences.h"
#include "core/rig/map_rig.h"
#include "tests/mesh/gltf_test_builder.h"
#include "tests/mesh/export_checks.h"
#include "tests/mesh/gltf_validator.h"

#include <gtest/gtest.h>
#include <webp/encode.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <unistd.h>

namespace autorig::mesh {
namespace {

using export_checks::top4;

using nlohmann::json;
using testing::GltfBuilder;
using testing::kFloat;
using testing::kUShort;

// Joints along a line, weights over two neighbouring joints per vertex.
rig::StandardRig test_rig(std::int64_t vertices) {
  rig::StandardRig r;
  for (int j = 0; j < rig::kNumJoints; ++j) r.joints.col(j) = Eigen::Vector3f(0.05f * j, 1.0f + 0.02f * j, 0.01f * j);
  r.skin = MatrixXf::Zero(rig::kNumJoints, vertices);
  for (std::int64_t v = 0; v < vertices; ++v) {
    r.skin(v % rig::kNumJoints, v) = 0.7f;
    r.skin((v + 1) % rig::kNumJoints, v) = 0.3f;
  }
  return r;
}


json doc_of(const std::string& glb) {
  std::uint32_t len = 0;
  std::memcpy(&len, glb.data() + 12, 4);
  return json::parse(glb.substr(20, len));
}

template <class T>
int accessor_with_bounds(GltfBuilder& g, const std::vector<T>& data, int type, const char* kind, std::size_t count) {
  const int a = g.accessor(g.view(data), type, kind, count);
  if (std::string(kind) == "VEC3") {
    json lo = {1e9, 1e9, 1e9}, hi = {-1e9, -1e9, -1e9};
    for (std::size_t v = 0; v < count; ++v)
      for (int c = 0; c < 3; ++c) {
        lo[c] = std::min(lo[c].get<double>(), static_cast<double>(data[3 * v + c]));
        hi[c] = std::max(hi[c].get<double>(), static_cast<double>(data[3 * v + c]));
      }
    g.j["accessors"][static_cast<std::size_t>(a)]["min"] = lo;
    g.j["accessors"][static_cast<std::size_t>(a)]["max"] = hi;
  }
  return a;
}

// A textured quad with every kind of attribute, drawn by two nodes (instanced), and a
// second mesh with a points primitive beside a triangle one.
GltfBuilder textured_scene() {
  GltfBuilder g;
  const std::vector<float> pos = {-0.5f, 0, 0, 0.5f, 0, 0, 0.5f, 1, 0, -0.5f, 1, 0};
  const std::vector<float> normal = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
  const std::vector<float> tangent = {1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1};
  const std::vector<float> colour = {1, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 1, 1, 1, 1, 1};
  const std::vector<float> uv = {0, 0, 1, 0, 1, 1, 0, 1};
  const std::vector<float> smile = {0, 0.1f, 0, 0, 0.1f, 0, 0, 0, 0, 0, 0, 0};
  const std::vector<std::uint16_t> idx = {0, 1, 2, 0, 2, 3};
  const std::string png = "\x89PNG\r\n\x1a\n-not-decoded-";
  const int p = accessor_with_bounds(g, pos, kFloat, "VEC3", 4);
  const int n = g.accessor(g.view(normal), kFloat, "VEC3", 4);
  const int t = g.accessor(g.view(tangent), kFloat, "VEC4", 4);
  const int c = g.accessor(g.view(colour), kFloat, "VEC4", 4);
  const int u = g.accessor(g.view(uv), kFloat, "VEC2", 4);
  const int m = accessor_with_bounds(g, smile, kFloat, "VEC3", 4);
  const int i = g.accessor(g.view(idx), kUShort, "SCALAR", 6);
  const int image_view = g.view(png.data(), png.size());
  g.j["meshes"] = json::array(
      {{{"name", "face"},
        {"extras", {{"targetNames", {"smile"}}}},
        {"primitives",
         {{{"attributes", {{"POSITION", p}, {"NORMAL", n}, {"TANGENT", t}, {"COLOR_0", c}, {"TEXCOORD_0", u}}},
           {"indices", i},
           {"material", 0},
           {"targets", {{{"POSITION", m}}}}}}}},
       {{"name", "props"},
        {"primitives", {{{"attributes", {{"POSITION", p}}}, {"mode", 0}}, {{"attributes", {{"POSITION", p}}}, {"indices", i}}}}}});
  g.j["materials"] = {{{"name", "skin"}, {"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}};
  g.j["textures"] = {{{"source", 0}, {"sampler", 0}}};
  g.j["samplers"] = {{{"magFilter", 9729}}};
  g.j["images"] = {{{"name", "albedo"}, {"mimeType", "image/png"}, {"bufferView", image_view}}};
  g.node({{"name", "root"}, {"translation", {0, 1, 0}}, {"children", {1, 2, 3}}});
  g.node({{"name", "a"}, {"mesh", 0}, {"scale", {2, 2, 2}}});
  g.node({{"name", "b"}, {"mesh", 0}, {"translation", {1, 0, 0}}});
  g.node({{"name", "c"}, {"mesh", 1}, {"rotation", {0, 0.70710678, 0, 0.70710678}}});
  g.j["scenes"] = {{{"nodes", {0}}}};
  g.j["scene"] = 0;
  return g;
}

// skinned_quad() with the POSITION bounds the validator asks for.
GltfBuilder skinned_quad() {
  GltfBuilder g = testing::skinned_quad();
  g.j["accessors"][0]["min"] = {-0.5, 1, 0};
  g.j["accessors"][0]["max"] = {0.5, 2, 0};
  return g;
}

gltfcheck::GltfValidatorOptions lenient() {
  gltfcheck::GltfValidatorOptions o;  // the user's node transforms and placements stay
  o.require_rest_bind_pose = false;
  o.require_untransformed_skinned_node = false;
  return o;
}

// Exports `input`, validates, re-imports: the same world vertices, the 22 joints, top-4 weights.
RiggedScene round_trip(const std::string& input, const RiggedSceneOptions& options = {}) {
  auto asset = import_asset_bytes(input, "glb");
  EXPECT_TRUE(asset.ok()) << asset.status();
  if (!asset.ok()) return {};
  const rig::StandardRig r = test_rig(asset->vertex_count());
  auto out = export_rigged_gltf(input, std::nullopt, "test", r, options);
  EXPECT_TRUE(out.ok()) << out.status();
  if (!out.ok()) return {};
  const auto v = gltfcheck::validate_glb(out->glb, lenient());
  EXPECT_TRUE(v.ok()) << v.report();
  auto again = import_asset_bytes(out->glb, "glb");
  EXPECT_TRUE(again.ok()) << again.status();
  if (!again.ok()) return *out;
  EXPECT_EQ(again->bones.size(), 22u);
  EXPECT_EQ(again->vertex_count(), asset->vertex_count());
  if (again->vertex_count() != asset->vertex_count()) return *out;
  EXPECT_LT((again->vertices - asset->vertices).cwiseAbs().maxCoeff(), 1e-5f);
  EXPECT_EQ(again->faces, asset->faces);
  const rig::StandardRig back = rig::map_to_standard(*again);
  EXPECT_TRUE(back.missing.empty());
  EXPECT_LT((back.joints - r.joints).cwiseAbs().maxCoeff(), 1e-5f);
  EXPECT_LT((back.skin - top4(r, *asset)).cwiseAbs().maxCoeff(), 1e-5f);
  return *out;
}

TEST(GltfRigExport, KeepsMaterialsTexturesAttributesAndMorphTargets) {
  const GltfBuilder g = textured_scene();
  const RiggedScene out = round_trip(g.glb());
  ASSERT_FALSE(out.glb.empty());
  const json d = doc_of(out.glb);
  for (const char* key : {"materials", "textures", "samplers", "images"}) EXPECT_EQ(d[key], g.j[key]) << key;
  ASSERT_EQ(d["meshes"].size(), 3u) << "node b draws its own copy of the instanced mesh";
  EXPECT_EQ(d["nodes"][2]["mesh"], 2);
  for (int m : {0, 2}) {
    const json& prim = d["meshes"][m]["primitives"][0];
    for (const char* a : {"POSITION", "NORMAL", "TANGENT", "COLOR_0", "TEXCOORD_0"})
      EXPECT_EQ(prim["attributes"][a], g.j["meshes"][0]["primitives"][0]["attributes"][a]) << a;
    EXPECT_TRUE(prim["attributes"].contains("JOINTS_0") && prim["attributes"].contains("WEIGHTS_0"));
    EXPECT_EQ(prim["targets"], g.j["meshes"][0]["primitives"][0]["targets"]);
    EXPECT_EQ(prim["material"], 0);
    EXPECT_EQ(d["meshes"][m]["extras"]["targetNames"], json({"smile"}));
  }
  EXPECT_NE(d["meshes"][0]["primitives"][0]["attributes"]["JOINTS_0"],
            d["meshes"][2]["primitives"][0]["attributes"]["JOINTS_0"]) << "each instance its own weights";
  EXPECT_TRUE(d["meshes"][1]["primitives"][0]["attributes"].contains("JOINTS_0")) << "points bound to the hips";
  for (int n = 0; n < 4; ++n) EXPECT_EQ(d["nodes"][n]["name"], g.j["nodes"][n]["name"]);
  EXPECT_EQ(d["nodes"][0]["translation"], g.j["nodes"][0]["translation"]);
  EXPECT_EQ(d["skins"].size(), 3u) << "three placements: a, b, c";
  EXPECT_EQ(d["nodes"][4]["name"], "hips");
  EXPECT_EQ(d["scenes"][0]["nodes"], json({0, 4}));
}

TEST(GltfRigExport, ReplacesAnOldSkinAndKeepsBindPositions) {
  const GltfBuilder g = skinned_quad();
  const RiggedScene out = round_trip(g.glb());
  const json d = doc_of(out.glb);
  ASSERT_EQ(d["skins"].size(), 1u);
  EXPECT_EQ(d["skins"][0]["joints"].size(), 22u);
  EXPECT_EQ(d["meshes"][0]["primitives"][0]["attributes"]["POSITION"], 0) << "positions not rewritten";
  EXPECT_EQ(d["nodes"][0]["name"], "Hips") << "the old joints stay as plain nodes";
  EXPECT_TRUE(out.warnings.empty());
}

TEST(GltfRigExport, BakesAFileSavedInAPose) {
  GltfBuilder g = skinned_quad();
  g.j["nodes"][1]["rotation"] = {0, 0, 0.38268343, 0.92387953};  // Spine bent 45° off its bind pose
  const RiggedScene out = round_trip(g.glb());
  const json d = doc_of(out.glb);
  EXPECT_NE(d["meshes"][0]["primitives"][0]["attributes"]["POSITION"], 0) << "bind-pose positions written";
  ASSERT_EQ(out.warnings.size(), 1u);
  EXPECT_NE(out.warnings[0].find("not in its bind pose"), std::string::npos) << out.warnings[0];
}

TEST(GltfRigExport, VrmHumanoidNamesTheNewJoints) {
  GltfBuilder g = skinned_quad();
  g.j["extensionsUsed"] = {"VRMC_vrm"};
  g.j["extensions"]["VRMC_vrm"] = {{"specVersion", "1.0"},
                                   {"meta", {{"name", "quad"}}},
                                   {"humanoid", {{"humanBones", {{"hips", {{"node", 0}}}, {"spine", {{"node", 1}}}}}}}};
  const RiggedScene out = round_trip(g.glb(), {JointNaming::kMixamo, 4});
  const json d = doc_of(out.glb);
  const json& vrm = d["extensions"]["VRMC_vrm"];
  EXPECT_EQ(vrm["meta"], g.j["extensions"]["VRMC_vrm"]["meta"]);
  ASSERT_EQ(vrm["humanoid"]["humanBones"].size(), 22u);
  EXPECT_EQ(vrm["humanoid"]["humanBones"]["hips"]["node"], 3);
  EXPECT_EQ(d["nodes"][3]["name"], "hips") << "a VRM keeps VRM names whatever was asked";
  auto again = import_asset_bytes(out.glb, "vrm");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->humanoid.size(), 22u);
}

TEST(GltfRigExport, Vrm0HumanoidAndFirstPersonNameTheNewJoints) {
  GltfBuilder g = skinned_quad();
  g.j["extensionsUsed"] = {"VRM"};
  g.j["extensions"]["VRM"] = {{"exporterVersion", "UniVRM-0.99"},
                              {"meta", {{"title", "quad"}}},
                              {"humanoid", {{"humanBones", {{{"bone", "hips"}, {"node", 0}}, {{"bone", "spine"}, {"node", 1}}}}}},
                              {"firstPerson", {{"firstPersonBone", 1}}},
                              {"secondaryAnimation", {{"boneGroups", json::array()}}}};
  const RiggedScene out = round_trip(g.glb());
  const json d = doc_of(out.glb);
  const json& vrm = d["extensions"]["VRM"];
  EXPECT_EQ(vrm["meta"], g.j["extensions"]["VRM"]["meta"]);
  EXPECT_EQ(vrm["secondaryAnimation"], g.j["extensions"]["VRM"]["secondaryAnimation"]);
  ASSERT_EQ(vrm["humanoid"]["humanBones"].size(), 22u);
  EXPECT_EQ(vrm["humanoid"]["humanBones"][0]["bone"], "hips");
  EXPECT_EQ(vrm["humanoid"]["humanBones"][0]["node"], 3);
  EXPECT_EQ(vrm["firstPerson"]["firstPersonBone"], 3 + rig::kHead);
  EXPECT_FALSE(d["extensions"].contains("VRMC_vrm")) << "a 0.x file stays 0.x";
  auto again = import_asset_bytes(out.glb, "vrm");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->humanoid.size(), 22u);
}

TEST(GltfRigExport, WritesAVrmOnRequest) {
  RiggedSceneOptions o;
  o.vrm = true;
  o.vrm_name = "quad";
  const RiggedScene out = round_trip(skinned_quad().glb(), o);
  const json d = doc_of(out.glb);
  const json& vrm = d["extensions"]["VRMC_vrm"];
  EXPECT_EQ(vrm["specVersion"], "1.0");
  EXPECT_EQ(vrm["meta"]["name"], "quad");
  EXPECT_FALSE(vrm["meta"]["authors"].empty());
  EXPECT_TRUE(vrm["meta"].contains("licenseUrl"));
  EXPECT_EQ(vrm["humanoid"]["humanBones"].size(), 22u);
  EXPECT_EQ(d["extensionsUsed"], json({"VRMC_vrm"}));
  auto again = import_asset_bytes(out.glb, "vrm");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->format, "vrm");
  EXPECT_EQ(again->humanoid.size(), 22u);
}

std::string webp_2x2() {
  const std::uint8_t rgba[16] = {255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255};
  std::uint8_t* out = nullptr;
  const std::size_t n = WebPEncodeLosslessRGBA(rgba, 2, 2, 8, &out);
  std::string bytes(reinterpret_cast<const char*>(out), n);
  WebPFree(out);
  return bytes;
}

TEST(GltfRigExport, WebpTexturesGetPngFallbacksOnRequest) {
  GltfBuilder g = skinned_quad();
  const std::string webp = webp_2x2();
  const int view = g.view(webp.data(), webp.size());
  g.j["images"] = {{{"name", "albedo"}, {"mimeType", "image/webp"}, {"bufferView", view}}};
  g.j["textures"] = {{{"extensions", {{"EXT_texture_webp", {{"source", 0}}}}}}};
  g.j["extensionsUsed"] = {"EXT_texture_webp"};
  g.j["extensionsRequired"] = {"EXT_texture_webp"};
  const std::string input = g.glb();

  const json plain = doc_of(round_trip(input).glb);
  EXPECT_EQ(plain["textures"], g.j["textures"]);
  EXPECT_EQ(plain["extensionsRequired"], json({"EXT_texture_webp"}));

  RiggedSceneOptions o;
  o.png_texture_fallback = true;
  const RiggedScene out = round_trip(input, o);
  const json d = doc_of(out.glb);
  ASSERT_EQ(d["images"].size(), 2u);
  EXPECT_EQ(d["images"][0], g.j["images"][0]) << "the WebP image is untouched";
  EXPECT_EQ(d["textures"][0]["source"], 1);
  EXPECT_EQ(d["textures"][0]["extensions"], g.j["textures"][0]["extensions"]);
  EXPECT_EQ(d["images"][1]["mimeType"], "image/png");
  EXPECT_EQ(d["images"][1]["name"], "albedo");
  EXPECT_FALSE(d.contains("extensionsRequired"));
  EXPECT_EQ(d["extensionsUsed"], json({"EXT_texture_webp"}));
  auto doc = load_gltf_document(out.glb, std::nullopt, "out", {});
  ASSERT_TRUE(doc.ok()) << doc.status();
  const auto& bv = doc->model.bufferViews[static_cast<std::size_t>(d["images"][1]["bufferView"].get<int>())];
  const auto& bytes = doc->model.buffers[static_cast<std::size_t>(bv.buffer)].data;
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(bytes.data()) + bv.byteOffset, 8), "\x89PNG\r\n\x1a\n");
}

TEST(GltfRigExport, SkinMustMatchTheFilesVertices) {
  const std::string input = skinned_quad().glb();
  auto out = export_rigged_gltf(input, std::nullopt, "test", test_rig(5));
  ASSERT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(out.status().message().find("4 vertices"), std::string::npos) << out.status();
  RiggedSceneOptions o;
  o.max_influences = 9;
  EXPECT_EQ(export_rigged_gltf(input, std::nullopt, "test", test_rig(4), o).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(GlbPack, EmbedsTheBuffersAndImagesOfItsFolderOnly) {
  const auto dir = std::filesystem::temp_directory_path() / ("autorig_pack_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir / "tex");
  GltfBuilder g = textured_scene();
  g.j["images"] = {{{"uri", "tex/albedo%20a.png"}}, {{"uri", "../outside.png"}}};
  g.j["textures"] = {{{"source", 0}}, {{"source", 1}}};
  const std::string image = "\x89PNG\r\n\x1a\n-pixels-";
  std::ofstream(dir / "tex" / "albedo a.png", std::ios::binary) << image;
  std::ofstream(dir / "outside.png", std::ios::binary) << image;
  std::ofstream(dir / "scene.bin", std::ios::binary) << g.bin;
  std::ofstream(dir / "scene.gltf") << g.with_buffer("scene.bin").dump();

  auto read = read_self_contained((dir / "scene.gltf").string());
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->format_hint, "glb");
  const std::vector<std::string>& warnings = read->warnings;
  const std::string* packed = &read->bytes;
  ASSERT_EQ(packed->substr(0, 4), "glTF");
  const json d = doc_of(*packed);
  EXPECT_EQ(d["images"][0]["mimeType"], "image/png");
  EXPECT_FALSE(d["images"][0].contains("uri"));
  EXPECT_EQ(d["images"][1]["uri"], "../outside.png") << "outside the folder: not read";
  ASSERT_FALSE(warnings.empty());
  for (const std::string& w : warnings) {
    EXPECT_TRUE(w.find("outside.png") != std::string::npos || w.find("image[1]") != std::string::npos) << w;
    EXPECT_EQ(w.find("albedo"), std::string::npos) << w;
  }
  EXPECT_EQ(d["buffers"].size(), 1u);
  EXPECT_FALSE(d["buffers"][0].contains("uri"));
  auto from_file = import_asset((dir / "scene.gltf").string());
  auto from_pack = import_asset_bytes(*packed, "glb");
  ASSERT_TRUE(from_file.ok() && from_pack.ok()) << from_pack.status();
  EXPECT_EQ(from_pack->vertices, from_file->vertices);
  std::filesystem::remove_all(dir);
}

// An OBJ with its .mtl and texture: converted by assimp keeping the material and the texture
// (embedded), the same surface.
TEST(SelfContained, ObjWithMtlAndTextureKeepsItsMaterial) {
  const auto dir = std::filesystem::temp_directory_path() / ("autorig_obj_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir / "tex");
  const std::string png = "\x89PNG\r\n\x1a\n-pixels-";
  std::ofstream(dir / "tex" / "skin.png", std::ios::binary) << png;
  std::ofstream(dir / "box.mtl") << "newmtl skin\nKd 0.8 0.6 0.5\nmap_Kd tex/skin.png\n";
  std::ofstream(dir / "box.obj") << "mtllib box.mtl\n"
                                    "v -0.5 0 0\nv 0.5 0 0\nv 0.5 1.8 0\nv -0.5 1.8 0\n"
                                    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                    "usemtl skin\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";
  auto read = read_self_contained((dir / "box.obj").string());
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->format_hint, "glb");
  const json d = doc_of(read->bytes);
  const auto material = std::find_if(d["materials"].begin(), d["materials"].end(),
                                     [](const json& m) { return m.value("name", "") == "skin"; });
  ASSERT_NE(material, d["materials"].end()) << d["materials"];
  ASSERT_TRUE((*material)["pbrMetallicRoughness"].contains("baseColorTexture"));
  ASSERT_EQ(d["images"].size(), 1u);
  EXPECT_EQ(d["images"][0]["mimeType"], "image/png");
  EXPECT_FALSE(d["images"][0].contains("uri")) << "the texture is inside the GLB";
  EXPECT_TRUE(d["meshes"][0]["primitives"][0]["attributes"].contains("TEXCOORD_0"));
  auto from_obj = import_asset((dir / "box.obj").string());
  auto from_glb = import_asset_bytes(read->bytes, "glb");
  ASSERT_TRUE(from_obj.ok() && from_glb.ok()) << from_glb.status();
  EXPECT_EQ(from_glb->face_count(), from_obj->face_count());
  EXPECT_LT((from_glb->vertices.rowwise().maxCoeff() - from_obj->vertices.rowwise().maxCoeff()).norm(), 1e-6f);
  EXPECT_LT((from_glb->vertices.rowwise().minCoeff() - from_obj->vertices.rowwise().minCoeff()).norm(), 1e-6f);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace autorig::mesh
