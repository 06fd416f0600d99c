#include "server/mesh_validation.h"

#include <gtest/gtest.h>

#include <string>
#include <tuple>

namespace autorig::server {
namespace {

namespace v1 = ::autorig::v1;

v1::PredictRequest tetrahedron() {
  v1::PredictRequest request;
  auto* arrays = request.mutable_mesh()->mutable_arrays();
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f}) arrays->add_vertices(v);
  for (int f : {0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3}) arrays->add_faces(f);
  return request;
}

std::string message_of(const v1::PredictRequest& request, const ServerConfig& config = {}) {
  auto decoded = decode_predict_request(request, config);
  EXPECT_FALSE(decoded.ok());
  EXPECT_EQ(decoded.status().code(), absl::StatusCode::kInvalidArgument);
  return std::string(decoded.status().message());
}

TEST(MeshValidationTest, AcceptsAValidMesh) {
  auto decoded = decode_predict_request(tetrahedron(), ServerConfig{});
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->item.mesh().vertices_size(), 12);
  EXPECT_EQ(decoded->item.mesh().faces_size(), 12);
}

TEST(MeshValidationTest, RejectsBadArraysNamingTheField) {
  auto r = tetrahedron();
  r.mutable_mesh()->mutable_arrays()->add_vertices(1.f);
  EXPECT_NE(message_of(r).find("mesh.arrays.vertices"), std::string::npos);

  r = tetrahedron();
  r.mutable_mesh()->mutable_arrays()->set_faces(4, 9);
  EXPECT_NE(message_of(r).find("vertex index 9"), std::string::npos);

  r = tetrahedron();
  r.mutable_mesh()->mutable_arrays()->set_vertices(5, std::numeric_limits<float>::quiet_NaN());
  EXPECT_NE(message_of(r).find("non-finite"), std::string::npos);

  r = tetrahedron();
  for (int i = 0; i < 12; ++i) r.mutable_mesh()->mutable_arrays()->set_vertices(i, 2.f);
  EXPECT_NE(message_of(r).find("zero extent"), std::string::npos);

  r = tetrahedron();
  r.mutable_mesh()->mutable_arrays()->clear_faces();
  EXPECT_NE(message_of(r).find("no faces"), std::string::npos);

  r = tetrahedron();
  r.add_joints(1.f);
  EXPECT_NE(message_of(r).find("joints"), std::string::npos);

  r = tetrahedron();
  r.mutable_options()->set_skin_top_k(23);
  EXPECT_NE(message_of(r).find("skin_top_k"), std::string::npos);

  r = tetrahedron();
  r.mutable_options()->set_output_format(static_cast<v1::OutputFormat>(7));
  EXPECT_NE(message_of(r).find("options.output_format"), std::string::npos);

  EXPECT_NE(message_of(v1::PredictRequest{}).find("neither file nor arrays"), std::string::npos);
}

// Meshes the rigger cannot rig are refused at admission, not by the worker after queueing:
// every face of zero area, and an extent that overflows float.
TEST(MeshValidationTest, RefusesWhatTheRiggerWouldRefuse) {
  auto flat = tetrahedron();
  for (int v = 0; v < 4; ++v) flat.mutable_mesh()->mutable_arrays()->set_vertices(3 * v + 2, 0.f);  // z = 0
  for (int f : {0, 1, 2}) flat.mutable_mesh()->mutable_arrays()->set_faces(f, f == 0 ? 0 : 1);  // (0, 1, 1)
  auto* faces = flat.mutable_mesh()->mutable_arrays()->mutable_faces();
  faces->Clear();
  for (int f : {0, 1, 1, 2, 2, 3}) faces->Add(f);  // two faces, each with a repeated vertex
  EXPECT_NE(message_of(flat).find("faces has zero area"), std::string::npos) << message_of(flat);

  auto huge = tetrahedron();
  huge.mutable_mesh()->mutable_arrays()->set_vertices(0, -3e38f);
  huge.mutable_mesh()->mutable_arrays()->set_vertices(3, 3e38f);
  EXPECT_NE(message_of(huge).find("beyond float range"), std::string::npos) << message_of(huge);

  // A finite extent with an infinite centre: x from 1e38 to 3e38, no faces, enough
  // vertices to sample from.  It was admitted, and normalized to NaN by the rigger
  // (fuzz_predict_request).
  v1::PredictRequest far;
  auto* cloud = far.mutable_mesh()->mutable_arrays();
  for (int i = 0; i < 1024; ++i)
    for (float c : {1e38f + 2e38f * (static_cast<float>(i) / 1023.f), static_cast<float>(i % 7), static_cast<float>(i % 5)})
      cloud->add_vertices(c);
  EXPECT_NE(message_of(far).find("beyond float range"), std::string::npos) << message_of(far);
}

TEST(MeshValidationTest, AMeshOverTheVertexLimitNamesTheLimit) {
  ServerConfig config;
  config.max_vertices = 3;
  EXPECT_NE(message_of(tetrahedron(), config).find("max_vertices"), std::string::npos);
}

TEST(MeshValidationTest, DecodesAnObjFileAndRejectsGarbage) {
  v1::PredictRequest request;
  request.mutable_mesh()->mutable_file()->set_data(
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n");
  request.mutable_mesh()->mutable_file()->set_format_hint("obj");
  auto decoded = decode_predict_request(request, ServerConfig{});
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->item.mesh().vertices_size(), 12);
  EXPECT_EQ(decoded->item.mesh().faces_size(), 12);

  request.mutable_mesh()->mutable_file()->set_data("glTF\x02\x00\x00\x00garbage");
  request.mutable_mesh()->mutable_file()->set_format_hint("glb");
  auto bad = decode_predict_request(request, ServerConfig{});
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
}

// With return_glb, a glTF-family file travels on to the worker (its scene is the output);
// other files, FBX output, or no GLB asked for: only the arrays.
TEST(MeshValidationTest, AGltfFileTravelsToTheWorkerWhenItsSceneIsReturned) {
  const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n";
  // The same tetrahedron as a glTF with a data: buffer: 4 positions, 12 indices.
  const float pos[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  const std::uint16_t idx[12] = {0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3};
  std::string bin(reinterpret_cast<const char*>(pos), sizeof pos);
  bin.append(reinterpret_cast<const char*>(idx), sizeof idx);
  static const char* kB64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string b64;
  for (std::size_t i = 0; i < bin.size(); i += 3) {
    const unsigned n = static_cast<unsigned char>(bin[i]) << 16 |
                       (i + 1 < bin.size() ? static_cast<unsigned char>(bin[i + 1]) << 8 : 0) |
                       (i + 2 < bin.size() ? static_cast<unsigned char>(bin[i + 2]) : 0);
    b64 += kB64[n >> 18 & 63];
    b64 += kB64[n >> 12 & 63];
    b64 += i + 1 < bin.size() ? kB64[n >> 6 & 63] : '=';
    b64 += i + 2 < bin.size() ? kB64[n & 63] : '=';
  }
  const std::string gltf =
      R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":72,"uri":"data:application/octet-stream;base64,)" + b64 +
      R"("}],"bufferViews":[{"buffer":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":24}],)"
      R"("accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,1]},)"
      R"({"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}]})";
  for (const auto& [data, glb, format, travels] :
       {std::tuple{gltf, true, v1::OUTPUT_FORMAT_GLB, true}, std::tuple{gltf, false, v1::OUTPUT_FORMAT_GLB, false},
        std::tuple{gltf, true, v1::OUTPUT_FORMAT_FBX, false}, std::tuple{obj, true, v1::OUTPUT_FORMAT_GLB, false}}) {
    v1::PredictRequest request;
    request.mutable_mesh()->mutable_file()->set_data(data);
    request.mutable_mesh()->mutable_file()->set_format_hint(data == obj ? "obj" : "gltf");
    request.mutable_options()->set_return_glb(glb);
    request.mutable_options()->set_output_format(format);
    auto decoded = decode_predict_request(request, ServerConfig{});
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    EXPECT_EQ(decoded->item.mesh().vertices_size(), 12);
    EXPECT_EQ(decoded->item.has_source_file(), travels) << "glb " << glb << " format " << format;
    if (travels) {
      EXPECT_EQ(decoded->item.source_file().data(), gltf);
    }
  }
}

}  // namespace
}  // namespace autorig::server
