// The asset stream between rig-import and rig-server (core/mesh/asset_codec.h): a full
// round trip, and every truncation or out-of-range index refused.
#include "core/mesh/asset_codec.h"

#include <gtest/gtest.h>

namespace autorig::mesh {
namespace {

RiggedAsset sample() {
  RiggedAsset a;
  a.source = "quad.fbx";
  a.format = "fbx";
  a.skins = 1;
  a.vertices.resize(3, 4);
  a.vertices << -0.5f, 0.5f, 0.5f, -0.5f, 1, 1, 2, 2, 0, 0, 0, 0.25f;
  a.faces.resize(3, 2);
  a.faces << 0, 0, 1, 2, 2, 3;
  a.parts = {{"body", 0, 4, 0, 2, {1, 0, 0}}};
  a.bones = {{"Hips", -1, Matrix4f::Identity()}, {"Spine", 0, Matrix4f::Identity()}};
  a.bones[1].bind_world(1, 3) = 1.5f;
  a.skin = MatrixXf::Zero(2, 4);
  a.skin << 1, 1, 0, 0.25f, 0, 0, 1, 0.75f;
  a.warnings = {"a texture is missing"};
  a.humanoid = {{"hips", 0}, {"spine", 1}};
  return a;
}

TEST(AssetCodec, RoundTripKeepsEverything) {
  const RiggedAsset a = sample();
  auto b = decode_asset(encode_asset(a), ImportLimits{});
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ(b->source, a.source);
  EXPECT_EQ(b->format, a.format);
  EXPECT_EQ(b->skins, 1);
  EXPECT_EQ(b->vertices, a.vertices);
  EXPECT_EQ(b->faces, a.faces);
  ASSERT_EQ(b->parts.size(), 1u);
  EXPECT_EQ(b->parts[0].name, "body");
  EXPECT_EQ(b->parts[0].face_count, 2);
  EXPECT_EQ(b->parts[0].gltf.node, 1);
  ASSERT_EQ(b->bones.size(), 2u);
  EXPECT_EQ(b->bones[1].name, "Spine");
  EXPECT_EQ(b->bones[1].parent, 0);
  EXPECT_EQ(b->bones[1].bind_world, a.bones[1].bind_world);
  EXPECT_EQ(b->skin, a.skin);
  EXPECT_EQ(b->warnings, a.warnings);
  ASSERT_EQ(b->humanoid.size(), 2u);
  EXPECT_EQ(b->humanoid[1].bone, 1);
  RiggedAsset bare;  // an unrigged, empty asset too
  auto c = decode_asset(encode_asset(bare), ImportLimits{});
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->vertex_count(), 0);
  EXPECT_FALSE(c->rigged());
}

TEST(AssetCodec, EveryTruncationAndTrailingByteIsAnError) {
  const std::string bytes = encode_asset(sample());
  for (std::size_t n = 0; n < bytes.size(); ++n)
    EXPECT_EQ(decode_asset(bytes.substr(0, n), ImportLimits{}).status().code(), absl::StatusCode::kInvalidArgument)
        << n << " of " << bytes.size() << " bytes";
  EXPECT_FALSE(decode_asset(bytes + "x", ImportLimits{}).ok());
}

TEST(AssetCodec, IndicesAndCountsAreChecked) {
  RiggedAsset face = sample();
  face.faces(2, 1) = 4;  // vertex 4 of 4
  EXPECT_FALSE(decode_asset(encode_asset(face), ImportLimits{}).ok());
  RiggedAsset parent = sample();
  parent.bones[0].parent = 0;  // its own parent
  EXPECT_FALSE(decode_asset(encode_asset(parent), ImportLimits{}).ok());
  RiggedAsset part = sample();
  part.parts[0].vertex_count = 5;
  EXPECT_FALSE(decode_asset(encode_asset(part), ImportLimits{}).ok());
  RiggedAsset humanoid = sample();
  humanoid.humanoid[0].bone = 2;
  EXPECT_FALSE(decode_asset(encode_asset(humanoid), ImportLimits{}).ok());
  ImportLimits few;
  few.max_vertices = 3;
  EXPECT_NE(decode_asset(encode_asset(sample()), few).status().message().find("max_vertices"), std::string::npos);
  few = ImportLimits{};
  few.max_bones = 1;
  EXPECT_FALSE(decode_asset(encode_asset(sample()), few).ok());
  few = ImportLimits{};
  few.max_decoded_bytes = 16;  // a 2 × 4 float skin is 32 bytes
  EXPECT_NE(decode_asset(encode_asset(sample()), few).status().message().find("max_decoded_bytes"), std::string::npos);
}

}  // namespace
}  // namespace autorig::mesh
