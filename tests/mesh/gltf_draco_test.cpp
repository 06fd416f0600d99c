// KHR_draco_mesh_compression: a skinned quad encoded with libdraco's encoder, read back
// through the importer; and damaged payloads.
#include "core/mesh/gltf_import.h"
#include "tests/mesh/draco_quad.h"

#include <gtest/gtest.h>

namespace autorig::mesh {
namespace {

using testing::draco_file;
using testing::DracoQuad;
using testing::encode_draco_quad;

TEST(GltfDraco, DecodesPositionsTrianglesAndSkin) {
  const DracoQuad q = encode_draco_quad();
  ASSERT_GE(q.points, 4);
  auto a = import_gltf(draco_file(q).glb(), std::nullopt, "draco.glb");
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->vertex_count(), q.points);
  EXPECT_EQ(a->face_count(), 2);
  const Eigen::Vector3f lo = a->vertices.rowwise().minCoeff(), hi = a->vertices.rowwise().maxCoeff();
  EXPECT_NEAR(lo.x(), -0.5f, 1e-5f);
  EXPECT_NEAR(hi.y(), 2.0f, 1e-5f);
  for (Eigen::Index v = 0; v < a->vertex_count(); ++v)  // the top row is skinned to Spine
    EXPECT_FLOAT_EQ(a->skin(a->vertices(1, v) > 1.5f ? 1 : 0, v), 1.0f) << "vertex " << v;
}

TEST(GltfDraco, CountMismatchAndDamageAreErrors) {
  DracoQuad q = encode_draco_quad();
  testing::GltfBuilder lying = draco_file(q);
  lying.j["accessors"][0]["count"] = q.points + 1;
  auto r = import_gltf(lying.glb(), std::nullopt, "draco.glb");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(std::string(r.status().message()).find("the POSITION accessor declares"), std::string::npos) << r.status();

  DracoQuad cut = q;
  cut.payload.resize(cut.payload.size() / 2);
  EXPECT_FALSE(import_gltf(draco_file(cut).glb(), std::nullopt, "draco.glb").ok());
  for (std::size_t at = 0; at < q.payload.size(); ++at) {
    DracoQuad bad = q;
    bad.payload[at] = static_cast<char>(bad.payload[at] ^ 0x55);
    (void)import_gltf(draco_file(bad).glb(), std::nullopt, "draco.glb");  // no crash
  }
}

}  // namespace
}  // namespace autorig::mesh
