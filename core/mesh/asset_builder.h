// Collects the parts an importer reads (world-space vertices, triangles, sparse skin
// weights) and assembles one RiggedAsset, checking the limits as it grows and running
// finalize_asset (asset_checks.h) at the end.
#pragma once

#include "core/mesh/asset.h"

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#include <cstdint>
#include <string>
#include <vector>

namespace autorig::mesh {

class AssetBuilder {
 public:
  AssetBuilder(std::string source, std::string format, const ImportLimits& limits);

  // Vertices and faces the limits still allow.
  std::int64_t vertices_left() const;
  std::int64_t faces_left() const;
  std::int64_t vertex_count() const { return vertex_count_; }

  // Appends a part: positions 3 × n (world space), triangles 3 × f indexing the part's own
  // vertices.  Returns the part's first vertex index in the asset.
  absl::StatusOr<std::int64_t> add_part(std::string name, Matrix3Xf positions, Matrix3Xi triangles,
                                        GltfSource gltf = {});

  // Adds weight w of `bone` to asset vertex v (repeated pairs accumulate).
  void add_weight(std::int64_t vertex, int bone, float w) { weights_.push_back({vertex, bone, w}); }

  void warn(std::string message) { warnings_.push_back(std::move(message)); }
  void set_skin_count(int skins) { skins_ = skins; }

  // Builds the asset with these bones (empty for an unrigged mesh) and the VRM table.
  absl::StatusOr<RiggedAsset> finish(std::vector<Bone> bones, std::vector<HumanoidBone> humanoid = {});

 private:
  struct Weight {
    std::int64_t vertex;
    int bone;
    float w;
  };
  std::string source_, format_;
  ImportLimits limits_;
  std::vector<MeshPart> parts_;
  std::vector<Matrix3Xf> positions_;
  std::vector<Matrix3Xi> triangles_;
  std::vector<Weight> weights_;
  std::vector<std::string> warnings_;
  std::int64_t vertex_count_ = 0, face_count_ = 0;
  int skins_ = 0;
};

}  // namespace autorig::mesh
