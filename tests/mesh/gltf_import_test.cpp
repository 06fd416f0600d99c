// glTF/GLB import on hand-made files: geometry, skins, node transforms, compression
// extensions, and one test per kind of bad input (each must fail cleanly, never crash).
#include "core/mesh/gltf_import.h"
#include "core/mesh/import.h"
#include "core/rig/map_rig.h"
#include "tests/mesh/gltf_test_builder.h"

#include <gtest/gtest.h>
#include <meshoptimizer.h>
#include <sys/resource.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

namespace autorig::mesh {
namespace {

using testing::GltfBuilder;
using testing::skinned_quad;
using namespace testing;  // component type constants

absl::StatusOr<RiggedAsset> import_glb(const GltfBuilder& g, const ImportLimits& limits = {}) {
  return import_gltf(g.glb(), std::nullopt, "test.glb", limits);
}

// Expects an InvalidArgument whose message contains `needle`.
void expect_error(const absl::StatusOr<RiggedAsset>& r, const std::string& needle,
                  absl::StatusCode code = absl::StatusCode::kInvalidArgument) {
  ASSERT_FALSE(r.ok()) << "expected an error containing \"" << needle << "\"";
  EXPECT_EQ(r.status().code(), code) << r.status();
  EXPECT_NE(std::string(r.status().message()).find(needle), std::string::npos) << r.status();
}

TEST(GltfImport, SkinnedQuadIgnoresMeshNodeTransform) {
  auto a = import_glb(skinned_quad());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->format, "glb");
  ASSERT_EQ(a->vertex_count(), 4);
  ASSERT_EQ(a->face_count(), 2);
  EXPECT_EQ(a->skins, 1);
  // The mesh node's scale of 100 is ignored: vertices stay where the skin puts them.
  EXPECT_NEAR(a->vertices(1, 2), 2.0f, 1e-6f);
  EXPECT_NEAR(a->vertices(0, 1), 0.5f, 1e-6f);
  EXPECT_EQ(a->faces(2, 1), 3);
  ASSERT_EQ(a->bones.size(), 2u);
  EXPECT_EQ(a->bones[0].name, "Hips");
  EXPECT_EQ(a->bones[1].parent, 0);
  EXPECT_NEAR(a->bones[1].bind_world(1, 3), 1.5f, 1e-6f);
  ASSERT_EQ(a->skin.rows(), 2);
  EXPECT_FLOAT_EQ(a->skin(0, 0), 1.0f);
  EXPECT_FLOAT_EQ(a->skin(1, 3), 1.0f);
  EXPECT_TRUE(a->warnings.empty());
}

TEST(GltfImport, SkinMatricesPlaceVertices) {
  // Local positions relative to the joints, inverse binds = identity: the skin moves them.
  GltfBuilder g = skinned_quad();
  const std::vector<float> ibm = identity_ibm(2, {0, 0, 0, 0, 0, 0});
  g.j["accessors"][4]["bufferView"] = g.view(ibm);
  auto a = import_glb(g);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_NEAR(a->vertices(1, 0), 2.0f, 1e-6f);  // 1 (local) + 1 (Hips)
  EXPECT_NEAR(a->vertices(1, 2), 3.5f, 1e-6f);  // 2 (local) + 1.5 (Spine world)
}

TEST(GltfImport, EmbeddedDataUriAndMemoryDispatch) {
  const std::string text = skinned_quad().gltf_embedded();
  auto a = import_asset_bytes(text, "");
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->format, "gltf");
  EXPECT_EQ(a->vertex_count(), 4);
}

TEST(GltfImport, UnskinnedMeshBelowJointIsBoundRigidly) {
  GltfBuilder g = skinned_quad();
  g.j["nodes"][1]["children"] = {3};
  g.node({{"name", "hat"}, {"mesh", 1}, {"translation", {0, 1, 0}}});
  g.j["meshes"].push_back(nlohmann::json::parse(R"({"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]})"));
  auto a = import_glb(g);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_EQ(a->vertex_count(), 8);
  ASSERT_EQ(a->parts.size(), 2u);
  // Depth-first node order puts the hat (below Spine) before the body.  Its node world is
  // Hips (0,1,0) · Spine (0,.5,0) · (0,1,0), and it is bound rigidly to Spine.
  EXPECT_NEAR(a->vertices(1, 0), 1.0f + 2.5f, 1e-6f);
  for (int v = 0; v < 4; ++v) EXPECT_FLOAT_EQ(a->skin(1, v), 1.0f);
}

TEST(GltfImport, QuantizedAttributes) {
  GltfBuilder g = skinned_quad();
  // KHR_mesh_quantization: SHORT normalized positions (×2 via the IBM) and UBYTE weights.
  // world = 2 × normalized: (-0.5,1,0) is stored as (-0.25,0.5,0); rows padded to 8 bytes.
  const std::vector<std::int16_t> pos = {-8192, 16384, 0, 0, 8192, 16384, 0, 0, 8192, 32767, 0, 0, -8192, 32767, 0, 0};
  const std::vector<std::uint8_t> w = {255, 0, 0, 0, 128, 127, 0, 0, 255, 0, 0, 0, 255, 0, 0, 0};
  const std::vector<std::uint8_t> j = {0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
  std::vector<float> ibm = identity_ibm(2, {0, 0, 0, 0, 0, 0});
  for (int k = 0; k < 2; ++k) ibm[16 * k] = ibm[16 * k + 5] = ibm[16 * k + 10] = 2.0f;
  for (int k = 0; k < 2; ++k) ibm[16 * k + 13] = k == 0 ? -1.0f : -1.5f;  // cancel the joint translations
  g.j["accessors"][0] = {{"bufferView", g.view(pos.data(), pos.size() * 2, 8)}, {"componentType", kShort},
                         {"type", "VEC3"}, {"count", 4}, {"normalized", true}};
  g.j["accessors"][3] = {{"bufferView", g.view(w)}, {"componentType", kUByte}, {"type", "VEC4"}, {"count", 4}, {"normalized", true}};
  g.j["accessors"][2]["bufferView"] = g.view(j);
  g.j["accessors"][4]["bufferView"] = g.view(ibm);
  g.j["extensionsUsed"] = {"KHR_mesh_quantization"};
  g.j["extensionsRequired"] = {"KHR_mesh_quantization"};
  auto a = import_glb(g);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_NEAR(a->vertices(0, 0), -0.5f, 1e-4f);
  EXPECT_NEAR(a->vertices(1, 3), 2.0f, 1e-4f);
  EXPECT_NEAR(a->skin(0, 1), 128.0f / 255.0f, 1e-6f);
  EXPECT_NEAR(a->skin.col(1).sum(), 1.0f, 1e-6f);
}

TEST(GltfImport, StripFanAndPointPrimitives) {
  GltfBuilder g = skinned_quad();
  const std::vector<std::uint16_t> strip = {0, 1, 3, 2};
  const int s = g.accessor(g.view(strip), kUShort, "SCALAR", 4);
  auto& prims = g.j["meshes"][0]["primitives"];
  prims.push_back({{"attributes", {{"POSITION", 0}, {"JOINTS_0", 2}, {"WEIGHTS_0", 3}}}, {"indices", s}, {"mode", 5}});
  prims.push_back({{"attributes", {{"POSITION", 0}, {"JOINTS_0", 2}, {"WEIGHTS_0", 3}}}, {"mode", 6}});
  prims.push_back({{"attributes", {{"POSITION", 0}}}, {"mode", 0}});
  auto a = import_glb(g);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->vertex_count(), 12);  // three surface primitives of 4 vertices, no welding
  EXPECT_EQ(a->face_count(), 6);
  // Strip 0 1 3 2: (0,1,3), then the odd triangle flips its winding: (1,2,3).
  EXPECT_EQ(a->faces(0, 2), 4 + 0);
  EXPECT_EQ(a->faces(1, 3), 4 + 2);
  EXPECT_EQ(a->faces(2, 3), 4 + 3);
  // Fan of 0 1 2 3: (0,1,2), (0,2,3).
  EXPECT_EQ(a->faces(0, 5), 8 + 0);
  EXPECT_EQ(a->faces(2, 5), 8 + 3);
  ASSERT_EQ(a->warnings.size(), 1u);
  EXPECT_NE(a->warnings[0].find("point/line"), std::string::npos);
}

TEST(GltfImport, SparseAccessorOverridesValues) {
  GltfBuilder g = skinned_quad();
  const std::vector<std::uint8_t> idx = {2};
  const std::vector<float> val = {0.5f, 2.5f, 0};
  const int iv = g.view(idx), vv = g.view(val);
  g.j["accessors"][0]["sparse"] = {{"count", 1}, {"indices", {{"bufferView", iv}, {"componentType", kUByte}}},
                                   {"values", {{"bufferView", vv}}}};
  auto a = import_glb(g);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_NEAR(a->vertices(1, 2), 2.5f, 1e-6f);
  EXPECT_NEAR(a->vertices(1, 3), 2.0f, 1e-6f);
}

// EXT_meshopt_compression: positions (ATTRIBUTES) and indices (TRIANGLES) compressed into
// buffer 0, decoded into a fallback buffer 1 that has no data.
GltfBuilder meshopt_quad(bool corrupt) {
  GltfBuilder g = skinned_quad();
  const std::vector<float> pos = {-0.5f, 1, 0, 0.5f, 1, 0, 0.5f, 2, 0, -0.5f, 2, 0};
  const std::vector<std::uint16_t> idx = {0, 1, 2, 0, 2, 3};
  std::vector<unsigned char> vbuf(meshopt_encodeVertexBufferBound(4, 12));
  vbuf.resize(meshopt_encodeVertexBuffer(vbuf.data(), vbuf.size(), pos.data(), 4, 12));
  std::vector<unsigned char> ibuf(meshopt_encodeIndexBufferBound(6, 4));
  const std::vector<unsigned> idx32(idx.begin(), idx.end());
  ibuf.resize(meshopt_encodeIndexBuffer(ibuf.data(), ibuf.size(), idx32.data(), 6));
  if (corrupt) vbuf.resize(vbuf.size() / 2);
  const int vsrc = g.view(vbuf), isrc = g.view(ibuf);
  auto src = [&](int view) { return g.j["bufferViews"][view]; };
  nlohmann::json pv = {{"buffer", 1}, {"byteOffset", 0}, {"byteLength", 48}, {"byteStride", 12},
                       {"extensions", {{"EXT_meshopt_compression",
                                        {{"buffer", 0}, {"byteOffset", src(vsrc)["byteOffset"]}, {"byteLength", vbuf.size()},
                                         {"byteStride", 12}, {"count", 4}, {"mode", "ATTRIBUTES"}}}}}};
  nlohmann::json iv = {{"buffer", 1}, {"byteOffset", 48}, {"byteLength", 12},
                       {"extensions", {{"EXT_meshopt_compression",
                                        {{"buffer", 0}, {"byteOffset", src(isrc)["byteOffset"]}, {"byteLength", ibuf.size()},
                                         {"byteStride", 2}, {"count", 6}, {"mode", "TRIANGLES"}}}}}};
  g.j["bufferViews"].push_back(pv);
  g.j["bufferViews"].push_back(iv);
  const int n = static_cast<int>(g.j["bufferViews"].size());
  g.j["accessors"][0]["bufferView"] = n - 2;
  g.j["accessors"][1]["bufferView"] = n - 1;
  g.j["buffers"] = {nullptr, {{"byteLength", 60}, {"extensions", {{"EXT_meshopt_compression", {{"fallback", true}}}}}}};
  g.j["extensionsUsed"] = {"EXT_meshopt_compression"};
  g.j["extensionsRequired"] = {"EXT_meshopt_compression"};
  return g;
}

TEST(GltfImport, MeshoptCompressedViewsMatchPlainImport) {
  auto plain = import_glb(skinned_quad());
  auto packed = import_glb(meshopt_quad(false));
  ASSERT_TRUE(plain.ok()) << plain.status();
  ASSERT_TRUE(packed.ok()) << packed.status();
  EXPECT_EQ(plain->vertices, packed->vertices);
  EXPECT_EQ(plain->faces, packed->faces);
}

TEST(GltfImport, MeshoptCorruptDataFails) { expect_error(import_glb(meshopt_quad(true)), "EXT_meshopt_compression"); }

TEST(GltfImport, MeshoptBadStrideRejectedBeforeDecoding) {
  GltfBuilder g = meshopt_quad(false);
  g.j["bufferViews"][g.j["bufferViews"].size() - 2]["extensions"]["EXT_meshopt_compression"]["byteStride"] = 6;
  expect_error(import_glb(g), "byteStride");
}

// Peak resident memory of this process so far (ctest runs each test in its own process).
std::int64_t peak_rss_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<std::int64_t>(u.ru_maxrss) * 1024;
}

// A few hundred bytes that claim 512 MiB of decoded data, within max_decoded_bytes: refused
// before anything is zero-filled (it was: rig-server's peak RSS went from 37 to 552 MB).
TEST(GltfImportErrors, MeshoptClaimsAreBoundedByTheCompressedBytes) {
  GltfBuilder buffer_claim = meshopt_quad(false);
  buffer_claim.j["buffers"][1]["byteLength"] = 512 << 20;
  expect_error(import_glb(buffer_claim), "meshopt fallback buffer 1 declares 536870912 bytes; the compressed views "
                                         "decoding into it cover 60");
  GltfBuilder view_claim = meshopt_quad(false);
  const std::size_t last = view_claim.j["bufferViews"].size() - 1;
  view_claim.j["bufferViews"][last]["byteLength"] = (512 << 20) - 48;
  view_claim.j["buffers"][1]["byteLength"] = 512 << 20;
  expect_error(import_glb(view_claim), "more than meshopt can (256:1)");
  EXPECT_LT(peak_rss_bytes(), 256ll << 20);
  EXPECT_TRUE(import_glb(meshopt_quad(false)).ok());
}

// ---- bad input: each must be an error, with a precise message -----------------------

TEST(GltfImportErrors, IndexOutOfRange) {
  GltfBuilder g = skinned_quad();
  const std::vector<std::uint16_t> idx = {0, 1, 7};
  g.j["accessors"][1] = {{"bufferView", g.view(idx)}, {"componentType", kUShort}, {"type", "SCALAR"}, {"count", 3}};
  expect_error(import_glb(g), "index 7 at position 2 is out of range");
}

TEST(GltfImportErrors, JointIndexOutOfRange) {
  GltfBuilder g = skinned_quad();
  const std::vector<std::uint8_t> joints = {0, 0, 0, 0, 5, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
  g.j["accessors"][2]["bufferView"] = g.view(joints);
  expect_error(import_glb(g), "JOINTS_0 of vertex 1 is 5, out of range");
}

TEST(GltfImportErrors, NanPosition) {
  GltfBuilder g = skinned_quad();
  const std::vector<float> pos = {-0.5f, 1, 0, std::numeric_limits<float>::quiet_NaN(), 1, 0, 0.5f, 2, 0, -0.5f, 2, 0};
  g.j["accessors"][0]["bufferView"] = g.view(pos);
  expect_error(import_glb(g), "vertex 1 has a NaN or infinite coordinate");
}

TEST(GltfImportErrors, InfiniteInverseBindMatrix) {
  GltfBuilder g = skinned_quad();
  std::vector<float> ibm = identity_ibm(2, {0, 1, 0, 0, 1.5f, 0});
  ibm[5] = std::numeric_limits<float>::infinity();
  g.j["accessors"][4]["bufferView"] = g.view(ibm);
  expect_error(import_glb(g), "inverseBindMatrices hold NaN or infinite values");
}

TEST(GltfImportErrors, NanWeight) {
  GltfBuilder g = skinned_quad();
  const std::vector<float> w = {1, 0, 0, 0, std::nanf(""), 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
  g.j["accessors"][3]["bufferView"] = g.view(w);
  expect_error(import_glb(g), "WEIGHTS_0 of vertex 1 is NaN");
}

TEST(GltfImportErrors, NoFaces) {
  GltfBuilder g = skinned_quad();
  g.j["meshes"][0]["primitives"][0]["mode"] = 0;  // POINTS
  expect_error(import_glb(g), "no faces");
  GltfBuilder empty;
  empty.j["scenes"] = {{{"nodes", nlohmann::json::array()}}};
  expect_error(import_gltf(empty.j.dump(), std::nullopt, "empty.gltf"), "no faces");
}

TEST(GltfImportErrors, DegenerateMesh) {
  GltfBuilder g = skinned_quad();
  const std::vector<float> pos(12, 0.25f);
  g.j["accessors"][0]["bufferView"] = g.view(pos);
  expect_error(import_glb(g), "degenerate mesh: all vertices are at one point");
  GltfBuilder line = skinned_quad();
  const std::vector<float> collinear = {0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0};
  line.j["accessors"][0]["bufferView"] = line.view(collinear);
  expect_error(import_glb(line), "every face has zero area");
}

TEST(GltfImportErrors, OverLimits) {
  ImportLimits few;
  few.max_vertices = 3;
  expect_error(import_glb(skinned_quad(), few), "exceeds the limit of 3");
  ImportLimits faces;
  faces.max_faces = 1;
  expect_error(import_glb(skinned_quad(), faces), "exceeds the limit of 5");  // 3 · max_faces + 2 indices
  ImportLimits bones;
  bones.max_bones = 1;
  expect_error(import_glb(skinned_quad(), bones), "over the limit of 1");
  ImportLimits bytes;
  bytes.max_file_bytes = 100;
  expect_error(import_glb(skinned_quad(), bytes), "file size limit");
}

TEST(GltfImportErrors, AccessorLongerThanItsView) {
  GltfBuilder g = skinned_quad();
  g.j["accessors"][0]["count"] = 5;  // the view holds 4 VEC3
  expect_error(import_glb(g), "need 60 bytes, bufferView 0 has 48");
  GltfBuilder off = skinned_quad();
  off.j["accessors"][0]["byteOffset"] = 4;
  expect_error(import_glb(off), "from byte 4");
}

TEST(GltfImportErrors, ViewOutsideBuffer) {
  GltfBuilder g = skinned_quad();
  g.j["bufferViews"][0]["byteOffset"] = 100000;
  expect_error(import_glb(g), "bufferView 0 [100000, +48) exceeds buffer 0");
}

TEST(GltfImportErrors, BufferLongerThanBinChunk) {
  GltfBuilder g = skinned_quad();
  g.bin.resize(g.bin.size() - 16);  // the BIN chunk loses its last 16 bytes; buffer 0 still claims them
  nlohmann::json j = skinned_quad().with_buffer(nullptr);
  GltfBuilder lying;
  lying.bin = g.bin;
  lying.j = j;
  lying.j.erase("buffers");
  std::string glb = lying.glb();  // writes byteLength = the short size; patch in the claimed one
  const std::string claimed = "\"byteLength\":" + std::to_string(skinned_quad().bin.size());
  const std::string actual = "\"byteLength\":" + std::to_string(lying.bin.size());
  const auto at = glb.find(actual);
  ASSERT_NE(at, std::string::npos);
  ASSERT_EQ(claimed.size(), actual.size());
  glb.replace(at, actual.size(), claimed);
  expect_error(import_gltf(glb, std::nullopt, "lying.glb"), "the GLB BIN chunk has");
}

TEST(GltfImportErrors, TruncatedGlbNeverCrashes) {
  const std::string glb = skinned_quad().glb();
  for (std::size_t cut = 0; cut < glb.size(); cut += 7) {
    auto r = import_gltf(std::string_view(glb).substr(0, cut), std::nullopt, "cut.glb");
    EXPECT_FALSE(r.ok()) << "cut at " << cut;
  }
  expect_error(import_gltf(std::string_view(glb).substr(0, glb.size() - 8), std::nullopt, "cut.glb"), "(truncated)");
}

TEST(GltfImportErrors, CorruptedBytesNeverCrash) {
  const std::string glb = skinned_quad().glb();
  for (std::size_t at = 0; at < glb.size(); at += 3) {
    std::string bad = glb;
    bad[at] = static_cast<char>(bad[at] ^ 0x5A);
    (void)import_gltf(bad, std::nullopt, "flip.glb");  // ok or error, but no crash or sanitizer report
  }
}

TEST(GltfImportErrors, ExternalBufferFromMemory) {
  GltfBuilder g = skinned_quad();
  expect_error(import_gltf(g.with_buffer("quad.bin").dump(), std::nullopt, "ext.gltf"),
               "cannot be read when importing from memory");
}

TEST(GltfImportErrors, ExternalBufferOutsideDirectory) {
  GltfBuilder g = skinned_quad();
  expect_error(import_gltf(g.with_buffer("../secret.bin").dump(), std::string("/tmp"), "ext.gltf"),
               "not a relative path inside the file's directory");
  expect_error(import_gltf(g.with_buffer("/etc/passwd").dump(), std::string("/tmp"), "ext.gltf"),
               "not a relative path inside the file's directory");
}

TEST(GltfImportErrors, DeepJsonNesting) {
  std::string text = "{\"asset\":{\"version\":\"2.0\"},\"extras\":";
  text += std::string(100000, '[') + std::string(100000, ']') + "}";
  expect_error(import_gltf(text, std::nullopt, "deep.gltf"), "JSON nests deeper than 64 levels");
}

TEST(GltfImportErrors, InvalidJson) {
  expect_error(import_gltf("{\"asset\": ", std::nullopt, "bad.gltf"), "invalid JSON");
  expect_error(import_gltf("hello", std::nullopt, "bad.gltf"), "neither a GLB container nor glTF JSON");
}

TEST(GltfImportErrors, UnsupportedRequiredExtension) {
  GltfBuilder g = skinned_quad();
  g.j["extensionsRequired"] = {"EXT_mesh_gpu_instancing"};
  expect_error(import_glb(g), "requires unsupported extension EXT_mesh_gpu_instancing", absl::StatusCode::kUnimplemented);
}

TEST(GltfImportErrors, NodeCycleAndTwoParents) {
  GltfBuilder g = skinned_quad();
  g.j["nodes"][1]["children"] = {0};
  expect_error(import_glb(g), "is part of a cycle");
  GltfBuilder two = skinned_quad();
  two.j["nodes"][2]["children"] = {1};
  expect_error(import_glb(two), "node 1: has two parents (0 and 2)");
  GltfBuilder c = skinned_quad();
  c.j["nodes"][0]["children"] = {0};
  expect_error(import_glb(c), "is its own child");
}

// The skinned quad under a chain of `links` identity nodes (Hips' parent the first link,
// each link's parent the next), the scene listing the quad's joint, then every link from
// leaf to root, then the mesh: a walk per listed root would cost links² matrix products.
GltfBuilder quad_under_chain(int links) {
  GltfBuilder g = skinned_quad();
  const int first = static_cast<int>(g.j["nodes"].size());
  nlohmann::json roots = {0};
  for (int k = 0; k < links; ++k) {
    g.node({{"children", {k == 0 ? 0 : first + k - 1}}});
    roots.push_back(first + k);
  }
  roots.push_back(2);
  g.j["scenes"][0]["nodes"] = roots;
  return g;
}

TEST(GltfImport, AChainListedLeafToRootIsWalkedOnce) {
  ImportLimits limits;
  limits.max_nodes = limits.max_node_depth = 200'000;
  auto a = import_glb(quad_under_chain(100'000), limits);  // quadratic: ~5·10⁹ products, minutes
  ASSERT_TRUE(a.ok()) << a.status();
  auto plain = import_glb(skinned_quad());
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(a->vertices, plain->vertices);
  ASSERT_EQ(a->bones.size(), 2u);
  EXPECT_EQ(a->bones[1].bind_world, plain->bones[1].bind_world);
}

TEST(GltfImportErrors, TooManyNodesOrTooDeep) {
  const ImportLimits limits;
  expect_error(import_glb(quad_under_chain(static_cast<int>(limits.max_node_depth) + 1)),
               "lies deeper than the limit of 1000 levels");
  EXPECT_TRUE(import_glb(quad_under_chain(static_cast<int>(limits.max_node_depth) - 1)).ok());
  GltfBuilder wide = skinned_quad();
  for (std::int64_t k = 0; k < limits.max_nodes; ++k) wide.node(nlohmann::json::object());
  expect_error(import_glb(wide), "nodes, more than the limit of 100000");
}

TEST(GltfImportErrors, BadNodeTransform) {
  GltfBuilder g = skinned_quad();
  g.j["nodes"][0]["rotation"] = {0, 0, 0, 0};
  expect_error(import_glb(g), "rotation quaternion has zero length");
  GltfBuilder m = skinned_quad();
  m.j["nodes"][0]["matrix"] = {1, 0, 0};
  expect_error(import_glb(m), "matrix has 3 numbers");
}

TEST(GltfImportErrors, WrongComponentTypes) {
  GltfBuilder g = skinned_quad();
  g.j["accessors"][3]["componentType"] = kUByte;  // integer weights must be normalized
  g.j["accessors"][3]["count"] = 4;
  expect_error(import_glb(g), "integer components must be normalized");
  GltfBuilder f = skinned_quad();
  f.j["accessors"][1]["componentType"] = kFloat;
  expect_error(import_glb(f), "component type 5126 is not allowed here");
}

// ---- files next to each other, images ------------------------------------------------

TEST(GltfImport, ExternalBufferAndMissingImageFromFile) {
  const auto dir = std::filesystem::temp_directory_path() / "autorig_gltf_ext_test";
  std::filesystem::create_directories(dir);
  GltfBuilder g = skinned_quad();
  nlohmann::json j = g.with_buffer("quad%20data.bin");
  j["images"] = {{{"uri", "missing_texture.png"}}};
  std::ofstream(dir / "quad data.bin", std::ios::binary) << g.bin;
  std::ofstream(dir / "quad.gltf") << j.dump();
  auto a = import_asset((dir / "quad.gltf").string());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->vertex_count(), 4);
  ASSERT_FALSE(a->warnings.empty());
  EXPECT_NE(a->warnings[0].find("missing_texture.png"), std::string::npos);
  std::filesystem::remove_all(dir);
}

// ---- VRM humanoid tables --------------------------------------------------------------

TEST(GltfImport, VrmHumanoidTables) {
  GltfBuilder g = skinned_quad();
  g.j["nodes"][0]["name"] = "bone_a";  // names no map knows: only the table can map them
  g.j["nodes"][1]["name"] = "bone_b";
  g.j["extensions"] = nlohmann::json::parse(
      R"({"VRM": {"humanoid": {"humanBones": [{"bone": "hips", "node": 0}, {"bone": "spine", "node": 1}]}}})");
  auto v0 = import_glb(g);
  ASSERT_TRUE(v0.ok()) << v0.status();
  EXPECT_EQ(v0->format, "vrm");
  ASSERT_EQ(v0->humanoid.size(), 2u);
  const rig::StandardRig r0 = rig::map_to_standard(*v0);
  EXPECT_EQ(r0.source_bone[0], "bone_a");
  EXPECT_EQ(r0.source_bone[1], "bone_b");

  g.j["extensions"] = nlohmann::json::parse(
      R"({"VRMC_vrm": {"humanoid": {"humanBones": {"hips": {"node": 0}, "chest": {"node": 1}}}}})");
  auto v1 = import_glb(g);
  ASSERT_TRUE(v1.ok()) << v1.status();
  const rig::StandardRig r1 = rig::map_to_standard(*v1);
  EXPECT_EQ(r1.source_bone[0], "bone_a");
  EXPECT_EQ(r1.source_bone[2], "bone_b");
  EXPECT_FALSE(r1.source_bone[1].has_value());
}

}  // namespace
}  // namespace autorig::mesh
