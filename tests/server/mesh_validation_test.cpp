#include "server/mesh_validation.h"

#include <gtest/gtest.h>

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

  EXPECT_NE(message_of(v1::PredictRequest{}).find("neither file nor arrays"), std::string::npos);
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

}  // namespace
}  // namespace autorig::server
