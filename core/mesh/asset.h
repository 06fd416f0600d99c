// What an importer produces and an exporter consumes.
//
// Geometry is kept exactly as the file has it: vertex order and count are preserved from
// input to output (no welding, no reordering), so per-vertex results line up with the
// caller's mesh.  All positions are in the file's units, in world space of the bind pose.
//
//   vertices   3 × V   float            faces   3 × F   int32 (indices into vertices)
//   skin       B × V   float (source bones; each column sums to 1 where weights exist)
#pragma once

#include <Eigen/Core>
#include <absl/status/statusor.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace autorig::mesh {

using Matrix3Xf = Eigen::Matrix<float, 3, Eigen::Dynamic>;
using Matrix3Xi = Eigen::Matrix<std::int32_t, 3, Eigen::Dynamic>;
using MatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>;
using Matrix4f = Eigen::Matrix4f;

// Where a part came from in a glTF file: the node that draws it, its mesh and primitive
// (all −1 for other formats).  Exporters that write the file's own scene back use it.
struct GltfSource {
  int node = -1, mesh = -1, primitive = -1;
};

// One source mesh primitive: a contiguous range of vertices and faces.
struct MeshPart {
  std::string name;
  std::int64_t vertex_offset = 0, vertex_count = 0;
  std::int64_t face_offset = 0, face_count = 0;
  GltfSource gltf;
};

// A bone of the source file's skeleton.
struct Bone {
  std::string name;
  int parent = -1;            // index into RiggedAsset::bones, −1 for a root
  Matrix4f bind_world = Matrix4f::Identity();  // world transform of the bone in the bind pose
};

// One entry of a VRM file's humanoid table (VRM 0.x `VRM.humanoid.humanBones`, VRM 1.0
// `VRMC_vrm.humanoid.humanBones`): the humanoid bone name ("hips", "leftUpperArm", …) and
// the bone that plays it.
struct HumanoidBone {
  std::string name;
  int bone = -1;  // index into RiggedAsset::bones
};

struct RiggedAsset {
  std::string source;  // file name or "<memory>", for messages
  Matrix3Xf vertices;  // 3 × V
  Matrix3Xi faces;     // 3 × F
  std::vector<MeshPart> parts;
  std::vector<Bone> bones;  // empty for an unrigged mesh
  MatrixXf skin;            // bones.size() × V; empty for an unrigged mesh
  int skins = 0;            // number of glTF skins / FBX skin deformers seen
  std::vector<std::string> warnings;  // tolerated problems (missing textures, …)
  std::string format;                 // "glb", "gltf", "fbx", "obj", "npz", … (what was read)
  std::vector<HumanoidBone> humanoid; // VRM humanoid table; empty when the file has none

  std::int64_t vertex_count() const { return vertices.cols(); }
  std::int64_t face_count() const { return faces.cols(); }
  bool rigged() const { return !bones.empty() && skin.size() > 0; }
};

// Explicit, configurable limits for untrusted input.
struct PackedGlb;  // glb_pack.h

struct ImportLimits {
  std::int64_t max_vertices = 2'000'000;
  std::int64_t max_faces = 4'000'000;
  std::int64_t max_bones = 1024;
  std::int64_t max_file_bytes = 512ll << 20;
  // Bytes an importer may allocate for data the file only describes (decompressed buffers:
  // EXT_meshopt_compression, Draco, zip members), so a small file cannot claim gigabytes.
  std::int64_t max_decoded_bytes = 1ll << 30;
  // glTF node hierarchies: real characters have hundreds of nodes, a few dozen deep.
  std::int64_t max_nodes = 100'000;
  std::int64_t max_node_depth = 1'000;
  // How the assimp formats (FBX, COLLADA, PLY, STL) are read; unset: assimp in this
  // process.  rig-server sets a sandboxed reader (sandbox/assimp_sandbox.h): assimp hangs and
  // leaks on some hostile files (docs/security.md).
  std::function<absl::StatusOr<RiggedAsset>(std::string_view bytes, const std::string& format,
                                            const std::string& source, const ImportLimits& limits)>
      assimp_reader;
  // How OBJ / FBX / COLLADA files are converted to a GLB that keeps their materials
  // (read_self_contained, assimp_gltf.h); unset: assimp in this process.  The worker sets
  // a sandboxed one for dataset files.
  std::function<absl::StatusOr<PackedGlb>(const std::string& path, const ImportLimits& limits)> assimp_converter;
};

}  // namespace autorig::mesh
