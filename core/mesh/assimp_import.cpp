#include "core/mesh/assimp_import.h"

#include "core/mesh/asset_builder.h"
#include "core/mesh/bind_pose.h"
#include "core/mesh/str_cat.h"

#include <assimp/Importer.hpp>
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/LU>

#include <algorithm>
#include <cctype>
#include <new>
#include <unordered_map>

namespace autorig::mesh {
namespace {

constexpr unsigned kFlags = aiProcess_Triangulate | aiProcess_ValidateDataStructure;

Eigen::Matrix4d to_eigen(const aiMatrix4x4& m) {  // aiMatrix4x4 is row-major: a1..a4 is row 0
  Eigen::Matrix4d e;
  e << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3, m.d4;
  return e;
}

struct Node {
  const aiNode* node;
  int parent;
  Eigen::Matrix4d world;
};

std::vector<Node> flatten(const aiNode* root) {
  std::vector<Node> nodes;
  std::vector<std::pair<const aiNode*, int>> stack = {{root, -1}};
  while (!stack.empty()) {
    const auto [n, parent] = stack.back();
    stack.pop_back();
    const Eigen::Matrix4d local = to_eigen(n->mTransformation);
    nodes.push_back({n, parent, parent >= 0 ? Eigen::Matrix4d(nodes[static_cast<std::size_t>(parent)].world * local) : local});
    const int self = static_cast<int>(nodes.size()) - 1;
    for (unsigned c = n->mNumChildren; c-- > 0;) stack.push_back({n->mChildren[c], self});
  }
  return nodes;
}

class SceneImporter {
 public:
  SceneImporter(const aiScene& scene, AssetBuilder& out, std::string_view what)
      : scene_(scene), out_(out), what_(what), nodes_(flatten(scene.mRootNode)) {}

  absl::StatusOr<RiggedAsset> run() {
    collect_bones();
    int skinned_meshes = 0;
    for (std::size_t i = 0; i < nodes_.size(); ++i) {
      const aiNode* n = nodes_[i].node;
      for (unsigned k = 0; k < n->mNumMeshes; ++k) {
        if (n->mMeshes[k] >= scene_.mNumMeshes) return bad(str_cat("node \"", n->mName.C_Str(), "\" names a missing mesh"));
        const aiMesh* mesh = scene_.mMeshes[n->mMeshes[k]];
        skinned_meshes += mesh->mNumBones > 0;
        if (auto st = add_mesh(static_cast<int>(i), *mesh); !st.ok()) return st;
      }
    }
    if (skipped_faces_ > 0) out_.warn(str_cat(skipped_faces_, " point/line faces skipped"));
    if (unweighted_ > 0) out_.warn(str_cat(unweighted_, " vertices have no skin weights"));
    out_.set_skin_count(skinned_meshes);
    return out_.finish(std::move(bones_));
  }

 private:
  absl::Status bad(std::string_view msg) const { return absl::InvalidArgumentError(str_cat(what_, ": ", msg)); }

  void collect_bones() {
    std::unordered_map<std::string, int> node_of;
    for (std::size_t i = 0; i < nodes_.size(); ++i) node_of.emplace(nodes_[i].node->mName.C_Str(), static_cast<int>(i));
    std::vector<char> mark(nodes_.size(), 0);
    std::vector<std::string> orphans;  // aiBones without a node
    for (unsigned m = 0; m < scene_.mNumMeshes; ++m)
      for (unsigned b = 0; b < scene_.mMeshes[m]->mNumBones; ++b) {
        const std::string name = scene_.mMeshes[m]->mBones[b]->mName.C_Str();
        const auto it = node_of.find(name);
        if (it != node_of.end()) mark[static_cast<std::size_t>(it->second)] = 1;
        else if (std::find(orphans.begin(), orphans.end(), name) == orphans.end()) orphans.push_back(name);
      }
    std::vector<char> named = mark;
    for (std::size_t i = 0; i < nodes_.size(); ++i) {
      if (!named[i]) continue;
      for (int p = nodes_[i].parent; p > 0; p = nodes_[static_cast<std::size_t>(p)].parent) mark[static_cast<std::size_t>(p)] = 1;
    }
    // Mesh-free nodes below a named bone (end bones): nodes_ is in DFS order, parents first.
    std::vector<char> below(nodes_.size(), 0);
    for (std::size_t i = 1; i < nodes_.size(); ++i) {
      const int p = nodes_[i].parent;
      below[i] = p >= 0 && (named[static_cast<std::size_t>(p)] || below[static_cast<std::size_t>(p)]);
      if (below[i] && nodes_[i].node->mNumMeshes == 0) mark[i] = 1;
    }
    bone_of_node_.assign(nodes_.size(), -1);
    for (std::size_t i = 0; i < nodes_.size(); ++i) {
      if (!mark[i]) continue;
      Bone bone;
      bone.name = nodes_[i].node->mName.C_Str();
      for (int p = nodes_[i].parent; p >= 0; p = nodes_[static_cast<std::size_t>(p)].parent)
        if (bone_of_node_[static_cast<std::size_t>(p)] >= 0) {
          bone.parent = bone_of_node_[static_cast<std::size_t>(p)];
          break;
        }
      bone.bind_world = nodes_[i].world.cast<float>();
      bone_of_node_[i] = static_cast<int>(bones_.size());
      bone_by_name_.emplace(bone.name, bone_of_node_[i]);
      bones_.push_back(std::move(bone));
    }
    unplaced_.assign(bones_.size(), 0);
    for (const auto& name : orphans) {  // placed later from the first mesh that uses it
      bone_by_name_.emplace(name, static_cast<int>(bones_.size()));
      unplaced_.push_back(1);
      Bone bone;
      bone.name = name;
      bones_.push_back(std::move(bone));
    }
    if (!orphans.empty()) out_.warn(str_cat(orphans.size(), " bones have no node in the scene graph; placed from their offset matrices"));
  }

  int nearest_bone(int node) const {
    for (int p = node; p >= 0; p = nodes_[static_cast<std::size_t>(p)].parent)
      if (bone_of_node_[static_cast<std::size_t>(p)] >= 0) return bone_of_node_[static_cast<std::size_t>(p)];
    return -1;
  }

  absl::Status add_mesh(int node, const aiMesh& mesh) {
    const std::string where = str_cat(what_, ": mesh \"", mesh.mName.C_Str(), "\"");
    const auto n = static_cast<std::int64_t>(mesh.mNumVertices);
    if (n > out_.vertices_left()) return absl::InvalidArgumentError(str_cat(where, ": vertices exceed the limit"));
    if (mesh.mVertices == nullptr && n > 0) return absl::InvalidArgumentError(str_cat(where, ": no positions"));
    Matrix3Xf local(3, n);
    for (std::int64_t v = 0; v < n; ++v)
      local.col(v) << mesh.mVertices[v].x, mesh.mVertices[v].y, mesh.mVertices[v].z;
    std::vector<std::int32_t> tri;
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      if (face.mNumIndices != 3) {
        ++skipped_faces_;
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        if (face.mIndices[k] >= mesh.mNumVertices)
          return absl::InvalidArgumentError(str_cat(where, ": face ", f, " index ", face.mIndices[k], " is out of range"));
        tri.push_back(static_cast<std::int32_t>(face.mIndices[k]));
      }
    }
    if (static_cast<std::int64_t>(tri.size() / 3) > out_.faces_left())
      return absl::InvalidArgumentError(str_cat(where, ": faces exceed the limit"));
    Matrix3Xi triangles = Eigen::Map<const Matrix3Xi>(tri.data(), 3, static_cast<Eigen::Index>(tri.size() / 3));
    const Eigen::Matrix4d& node_world = nodes_[static_cast<std::size_t>(node)].world;

    if (mesh.mNumBones == 0) {
      auto offset = out_.add_part(mesh.mName.C_Str(), transform_positions(local, node_world), std::move(triangles));
      if (!offset.ok()) return offset.status();
      if (const int bone = nearest_bone(node); bone >= 0)
        for (std::int64_t v = 0; v < n; ++v) out_.add_weight(*offset + v, bone, 1.0f);
      else if (!bones_.empty())
        unweighted_ += n;
      return absl::OkStatus();
    }

    // Skinned: one skinning matrix per aiBone, influences gathered per vertex.
    std::vector<Eigen::Matrix4d> mats(mesh.mNumBones);
    std::vector<int> bone_index(mesh.mNumBones);
    std::vector<std::vector<std::pair<int, float>>> per_vertex(static_cast<std::size_t>(n));
    for (unsigned b = 0; b < mesh.mNumBones; ++b) {
      const aiBone& bone = *mesh.mBones[b];
      const int index = bone_by_name_.at(bone.mName.C_Str());
      bone_index[b] = index;
      const Eigen::Matrix4d offset = to_eigen(bone.mOffsetMatrix);
      if (!offset.allFinite()) return absl::InvalidArgumentError(str_cat(where, ": bone \"", bone.mName.C_Str(), "\" has a non-finite offset matrix"));
      if (unplaced_[static_cast<std::size_t>(index)]) {  // no node: its bind pose is offset⁻¹ in this mesh
        bones_[static_cast<std::size_t>(index)].bind_world = (node_world * offset.inverse()).cast<float>();
        unplaced_[static_cast<std::size_t>(index)] = 0;
      }
      mats[b] = bones_[static_cast<std::size_t>(index)].bind_world.cast<double>() * offset;
      for (unsigned k = 0; k < bone.mNumWeights; ++k) {
        const aiVertexWeight& w = bone.mWeights[k];
        if (w.mVertexId >= mesh.mNumVertices)
          return absl::InvalidArgumentError(str_cat(where, ": bone \"", bone.mName.C_Str(), "\" weights vertex ", w.mVertexId,
                                                    ", out of range"));
        if (!(w.mWeight >= 0.0f)) return absl::InvalidArgumentError(str_cat(where, ": negative or NaN weight"));
        per_vertex[w.mVertexId].push_back({static_cast<int>(b), w.mWeight});
      }
    }
    BindInfluences inf;
    for (const auto& list : per_vertex) {
      for (const auto& [slot, w] : list) inf.add(slot, w);
      inf.end_vertex();
    }
    std::int64_t zero = 0;
    Matrix3Xf world = bind_pose_positions(local, inf, mats, node_world, &zero);
    unweighted_ += zero;
    auto offset = out_.add_part(mesh.mName.C_Str(), std::move(world), std::move(triangles));
    if (!offset.ok()) return offset.status();
    for (std::int64_t v = 0; v < n; ++v)
      for (const auto& [slot, w] : per_vertex[static_cast<std::size_t>(v)])
        out_.add_weight(*offset + v, bone_index[static_cast<std::size_t>(slot)], w);
    return absl::OkStatus();
  }

  const aiScene& scene_;
  AssetBuilder& out_;
  std::string_view what_;
  std::vector<Node> nodes_;
  std::vector<Bone> bones_;
  std::vector<int> bone_of_node_;
  std::vector<char> unplaced_;
  std::unordered_map<std::string, int> bone_by_name_;
  std::int64_t skipped_faces_ = 0, unweighted_ = 0;
};

void configure(Assimp::Importer& imp) {
  imp.SetPropertyBool(AI_CONFIG_IMPORT_FBX_PRESERVE_PIVOTS, false);  // no $AssimpFbx$ helper nodes
  imp.SetPropertyBool(AI_CONFIG_IMPORT_REMOVE_EMPTY_BONES, false);   // keep weightless bones (Hips…)
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

absl::StatusOr<RiggedAsset> from_scene(const aiScene* scene, const Assimp::Importer& imp, const std::string& format,
                                       const std::string& source, const ImportLimits& limits) {
  if (scene == nullptr) return absl::InvalidArgumentError(str_cat(source, ": assimp: ", imp.GetErrorString()));
  if (scene->mRootNode == nullptr) return absl::InvalidArgumentError(str_cat(source, ": assimp: scene has no root node"));
  AssetBuilder out(source, format, limits);
  return SceneImporter(*scene, out, source).run();
}

}  // namespace

absl::StatusOr<RiggedAsset> import_assimp_bytes(std::string_view bytes, const std::string& extension,
                                                const std::string& source, const ImportLimits& limits) {
  if (static_cast<std::int64_t>(bytes.size()) > limits.max_file_bytes)
    return absl::InvalidArgumentError(str_cat(source, ": ", bytes.size(), " bytes exceed the file size limit"));
  try {
    Assimp::Importer imp;
    configure(imp);
    const aiScene* scene = imp.ReadFileFromMemory(bytes.data(), bytes.size(), kFlags, extension.c_str());
    return from_scene(scene, imp, lower(extension), source, limits);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(str_cat(source, ": out of memory while importing"));
  }
}

}  // namespace autorig::mesh
