// The skinned quad of skinned_quad() with KHR_draco_mesh_compression (libdraco's encoder):
// the Draco tests and the fuzz seeds.
#pragma once

#include "tests/mesh/gltf_test_builder.h"

#include <draco/compression/decode.h>
#include <draco/compression/encode.h>
#include <draco/mesh/triangle_soup_mesh_builder.h>

#include <string>

namespace autorig::mesh::testing {

struct DracoQuad {
  std::string payload;
  int points = 0;
  int pos_id = 0, joints_id = 0, weights_id = 0;
};

// The quad of skinned_quad(): vertices 0,1 (y = 1) on joint 0, 2,3 (y = 2) on joint 1.
inline DracoQuad encode_draco_quad() {
  const float p[4][3] = {{-0.5f, 1, 0}, {0.5f, 1, 0}, {0.5f, 2, 0}, {-0.5f, 2, 0}};
  const std::uint8_t j[4][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}};
  const float w[4][4] = {{1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}, {1, 0, 0, 0}};
  const int tris[2][3] = {{0, 1, 2}, {0, 2, 3}};
  draco::TriangleSoupMeshBuilder b;
  b.Start(2);
  const int pa = b.AddAttribute(draco::GeometryAttribute::POSITION, 3, draco::DT_FLOAT32);
  const int ja = b.AddAttribute(draco::GeometryAttribute::GENERIC, 4, draco::DT_UINT8);
  const int wa = b.AddAttribute(draco::GeometryAttribute::GENERIC, 4, draco::DT_FLOAT32);
  for (int f = 0; f < 2; ++f) {
    const int* t = tris[f];
    b.SetAttributeValuesForFace(pa, draco::FaceIndex(f), p[t[0]], p[t[1]], p[t[2]]);
    b.SetAttributeValuesForFace(ja, draco::FaceIndex(f), j[t[0]], j[t[1]], j[t[2]]);
    b.SetAttributeValuesForFace(wa, draco::FaceIndex(f), w[t[0]], w[t[1]], w[t[2]]);
  }
  std::unique_ptr<draco::Mesh> mesh = b.Finalize();
  draco::Encoder enc;
  enc.SetSpeedOptions(5, 5);
  draco::EncoderBuffer buf;
  DracoQuad q;
  if (!enc.EncodeMeshToBuffer(*mesh, &buf).ok()) return q;  // empty payload: the caller's check fails
  q.payload.assign(buf.data(), buf.size());
  q.pos_id = static_cast<int>(mesh->attribute(pa)->unique_id());
  q.joints_id = static_cast<int>(mesh->attribute(ja)->unique_id());
  q.weights_id = static_cast<int>(mesh->attribute(wa)->unique_id());
  draco::DecoderBuffer in;  // the point count the file must declare is the decoded one
  in.Init(buf.data(), buf.size());
  draco::Decoder dec;
  q.points = static_cast<int>(dec.DecodeMeshFromBuffer(&in).value()->num_points());
  return q;
}

inline GltfBuilder draco_file(const DracoQuad& q) {
  GltfBuilder g = skinned_quad();
  const int view = g.view(q.payload.data(), q.payload.size());
  // Accessors without bufferViews: the Draco payload holds the data.
  g.j["accessors"][0] = {{"componentType", kFloat}, {"type", "VEC3"}, {"count", q.points}};
  g.j["accessors"][1] = {{"componentType", kUShort}, {"type", "SCALAR"}, {"count", 6}};
  g.j["accessors"][2] = {{"componentType", kUByte}, {"type", "VEC4"}, {"count", q.points}};
  g.j["accessors"][3] = {{"componentType", kFloat}, {"type", "VEC4"}, {"count", q.points}};
  g.j["meshes"][0]["primitives"][0]["extensions"] = {
      {"KHR_draco_mesh_compression",
       {{"bufferView", view}, {"attributes", {{"POSITION", q.pos_id}, {"JOINTS_0", q.joints_id}, {"WEIGHTS_0", q.weights_id}}}}}};
  g.j["extensionsUsed"] = {"KHR_draco_mesh_compression"};
  g.j["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  return g;
}

}  // namespace autorig::mesh::testing
