// Data: the untouched avatars of ../shared/data/originals (7–8 meshes, 2 materials, 4
// embedded WebP textures, UVs, quantized and meshopt-compressed geometry, 96 morph targets)
// rigged with their own skeleton mapped to the 22 joints and written back as their own
// scene (core/mesh/gltf_rig_export.h).  Everything that is not the rig must come back to
// the same values: every original bufferView's bytes (decoded), accessor, material,
// texture, sampler, image, mesh (skin attributes aside: morph targets and their names
// included) and node; the validator finds no error; the file imports to the same vertices
// with the 22 joints and the top-4 weights.
#include "core/mesh/glb_export.h"
#include "core/mesh/gltf_document.h"
#include "core/mesh/gltf_rig_export.h"
#include "core/mesh/import.h"
#include "core/mesh/skin_influences.h"
#include "core/rig/map_rig.h"
#include "tests/mesh/export_checks.h"
#include "tests/mesh/gltf_validator.h"

#include "tests/shared_data.h"
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace autorig::mesh {
namespace {

using export_checks::top4;

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<fs::path> originals() {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fs::path(AUTORIG_SHARED_DATA_DIR) / "originals", ec))
    if (e.path().extension() == ".glb") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

std::string read(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return std::move(s).str();
}

std::string view_bytes(const GltfDocument& d, std::size_t view) {
  const json& v = d.json["bufferViews"][view];
  const auto& data = d.model.buffers.at(v.value("buffer", 0u)).data;
  const std::size_t offset = v.value("byteOffset", 0u), length = v.value("byteLength", 0u);
  return std::string(reinterpret_cast<const char*>(data.data()) + offset, length);
}

json without_skin_attributes(json mesh) {
  for (json& p : mesh["primitives"])
    for (auto it = p["attributes"].begin(); it != p["attributes"].end();)
      it = it.key().rfind("JOINTS_", 0) == 0 || it.key().rfind("WEIGHTS_", 0) == 0 ? p["attributes"].erase(it)
                                                                                   : std::next(it);
  return mesh;
}

void expect_same(const json& a, const json& b, const char* key) {
  EXPECT_EQ(a.value(key, json::array()), b.value(key, json::array())) << key << " differ";
}


TEST(RiggedSceneData, OriginalAvatarsKeepEverythingButTheRig) {
  const auto files = originals();
  if (files.empty()) AUTORIG_SKIP_WITHOUT_DATA() << "no originals under " << AUTORIG_SHARED_DATA_DIR;
  for (const fs::path& file : files) {
    SCOPED_TRACE(file.filename().string());
    const std::string input = read(file);
    auto asset = import_asset(file.string());
    ASSERT_TRUE(asset.ok()) << asset.status();
    const rig::StandardRig rig = rig::map_to_standard(*asset);
    ASSERT_TRUE(rig.missing.empty());
    auto out = export_rigged_gltf(input, file.parent_path().string(), file.string(), rig);
    ASSERT_TRUE(out.ok()) << out.status();

    auto before = load_gltf_document(input, std::nullopt, "input", {});
    auto after = load_gltf_document(out->glb, std::nullopt, "output", {});
    ASSERT_TRUE(before.ok() && after.ok()) << after.status();
    const json &a = before->json, &b = after->json;
    ASSERT_GE(a["meshes"].size(), 7u);
    ASSERT_EQ(a["meshes"].size(), b["meshes"].size());
    int targets = 0;
    for (std::size_t m = 0; m < a["meshes"].size(); ++m) {
      EXPECT_EQ(without_skin_attributes(a["meshes"][m]), without_skin_attributes(b["meshes"][m])) << "mesh " << m;
      for (const json& p : b["meshes"][m]["primitives"]) {
        EXPECT_TRUE(p["attributes"].contains("JOINTS_0") && p["attributes"].contains("WEIGHTS_0"));
        targets += static_cast<int>(p.value("targets", json::array()).size());
      }
    }
    EXPECT_EQ(targets, 96) << "morph targets (face and teeth)";
    for (const char* key : {"materials", "textures", "samplers", "images"}) expect_same(a, b, key);
    ASSERT_FALSE(b.value("images", json::array()).empty());
    for (std::size_t i = 0; i < a["accessors"].size(); ++i) EXPECT_EQ(a["accessors"][i], b["accessors"][i]) << i;
    for (std::size_t v = 0; v < a["bufferViews"].size(); ++v)
      EXPECT_TRUE(view_bytes(*before, v) == view_bytes(*after, v)) << "bufferView " << v << " bytes differ";
    for (std::size_t n = 0; n < a["nodes"].size(); ++n) {
      json old_node = a["nodes"][n], new_node = b["nodes"][n];
      old_node.erase("skin");
      new_node.erase("skin");
      EXPECT_EQ(old_node, new_node) << "node " << n;
    }
    EXPECT_EQ(b["nodes"].size(), a["nodes"].size() + rig::kNumJoints);

    gltfcheck::GltfValidatorOptions lenient;  // the user's node transforms and IBM placements stay
    lenient.require_rest_bind_pose = false;
    lenient.require_untransformed_skinned_node = false;
    const auto v = gltfcheck::validate_glb(out->glb, lenient);
    EXPECT_TRUE(v.ok()) << v.report();

    auto again = import_asset_bytes(out->glb, "glb");
    ASSERT_TRUE(again.ok()) << again.status();
    ASSERT_EQ(again->bones.size(), 22u);
    ASSERT_EQ(again->vertex_count(), asset->vertex_count());
    const float size = (asset->vertices.rowwise().maxCoeff() - asset->vertices.rowwise().minCoeff()).maxCoeff();
    EXPECT_LT((again->vertices - asset->vertices).cwiseAbs().maxCoeff(), 1e-4f * size);
    const rig::StandardRig back = rig::map_to_standard(*again);
    EXPECT_TRUE(back.missing.empty());
    EXPECT_LT((back.joints - rig.joints).cwiseAbs().maxCoeff(), 1e-5f * size);
    EXPECT_LT((back.skin - top4(rig, *asset)).cwiseAbs().maxCoeff(), 1e-5f);
  }
}

}  // namespace
}  // namespace autorig::mesh
