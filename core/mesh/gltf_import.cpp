#include "core/mesh/gltf_import.h"

#include "core/mesh/asset_builder.h"
#include "core/mesh/bind_pose.h"
#include "core/mesh/gltf_document.h"
#include "core/mesh/gltf_primitive.h"
#include "core/mesh/gltf_scene.h"
#include "core/mesh/gltf_vrm.h"

#include "core/mesh/str_cat.h"

#include <cmath>
#include <new>

namespace autorig::mesh {
namespace {

absl::Status bad(std::string_view what, std::string_view msg) {
  return absl::InvalidArgumentError(str_cat(what, ": ", msg));
}

struct Bones {
  std::vector<Bone> bones;
  std::vector<int> of_node;  // bone index per node, −1 if the node is not a joint
};

absl::StatusOr<Bones> collect_bones(const tinygltf::Model& m, const GltfScene& scene, const ImportLimits& limits,
                                    std::string_view what) {
  const int n = static_cast<int>(m.nodes.size());
  Bones b;
  b.of_node.assign(static_cast<std::size_t>(n), -1);
  std::vector<char> is_joint(static_cast<std::size_t>(n), 0);
  for (std::size_t s = 0; s < m.skins.size(); ++s) {
    const auto& joints = m.skins[s].joints;
    if (joints.empty()) return bad(what, str_cat("skin ", s, " has no joints"));
    if (static_cast<std::int64_t>(joints.size()) > limits.max_bones)
      return bad(what, str_cat("skin ", s, " has ", joints.size(), " joints, over the limit of ", limits.max_bones));
    for (int j : joints) {
      if (j < 0 || j >= n) return bad(what, str_cat("skin ", s, " names joint node ", j, ", which does not exist"));
      is_joint[static_cast<std::size_t>(j)] = 1;
    }
  }
  for (int node : scene.all_order) {
    if (!is_joint[static_cast<std::size_t>(node)]) continue;
    Bone bone;
    bone.name = m.nodes[static_cast<std::size_t>(node)].name;
    if (bone.name.empty()) bone.name = str_cat("node_", node);
    for (int p = scene.parent[static_cast<std::size_t>(node)]; p >= 0; p = scene.parent[static_cast<std::size_t>(p)])
      if (b.of_node[static_cast<std::size_t>(p)] >= 0) {
        bone.parent = b.of_node[static_cast<std::size_t>(p)];
        break;
      }
    bone.bind_world = scene.world[static_cast<std::size_t>(node)].cast<float>();
    b.of_node[static_cast<std::size_t>(node)] = static_cast<int>(b.bones.size());
    b.bones.push_back(std::move(bone));
  }
  if (static_cast<std::int64_t>(b.bones.size()) > limits.max_bones)
    return bad(what, str_cat(b.bones.size(), " bones exceed the limit of ", limits.max_bones));
  return b;
}

// Nearest joint at or above `node`, as a bone index, or −1.
int nearest_bone(const GltfScene& scene, const Bones& bones, int node) {
  for (int p = node; p >= 0; p = scene.parent[static_cast<std::size_t>(p)])
    if (bones.of_node[static_cast<std::size_t>(p)] >= 0) return bones.of_node[static_cast<std::size_t>(p)];
  return -1;
}

// Per-vertex influences of a skinned primitive; slots index the skin's joints.
absl::StatusOr<BindInfluences> primitive_influences(const PrimitiveData& prim, std::size_t skin_joints, std::string_view what) {
  BindInfluences inf;
  const Eigen::Index n = prim.positions.cols();
  inf.offsets.reserve(static_cast<std::size_t>(n) + 1);
  for (Eigen::Index v = 0; v < n; ++v) {
    for (std::size_t k = 0; k < prim.joints.size(); ++k)
      for (int c = 0; c < 4; ++c) {
        const float w = prim.weights[k](c, v);
        if (!std::isfinite(w)) return bad(what, str_cat("WEIGHTS_", k, " of vertex ", v, " is NaN or infinite"));
        if (w < 0.0f) return bad(what, str_cat("WEIGHTS_", k, " of vertex ", v, " is negative (", w, ")"));
        if (w == 0.0f) continue;
        const std::uint32_t j = prim.joints[k](c, v);
        if (j >= skin_joints)
          return bad(what, str_cat("JOINTS_", k, " of vertex ", v, " is ", j, ", out of range (skin has ",
                                        skin_joints, " joints)"));
        inf.add(static_cast<int>(j), w);
      }
    inf.end_vertex();
  }
  return inf;
}

struct Importer {
  const GltfDocument& doc;
  const GltfScene& scene;
  const Bones& bones;
  AssetBuilder& out;
  std::string_view what;
  std::vector<std::optional<std::vector<Eigen::Matrix4d>>> skin_cache;
  std::int64_t unweighted = 0, skipped = 0;

  absl::Status add_node(int node) {
    const tinygltf::Model& m = doc.model;
    const tinygltf::Node& nd = m.nodes[static_cast<std::size_t>(node)];
    if (nd.mesh < 0) return absl::OkStatus();
    if (nd.mesh >= static_cast<int>(m.meshes.size()))
      return bad(what, str_cat("node ", node, " names mesh ", nd.mesh, ", which does not exist"));
    if (nd.skin >= static_cast<int>(m.skins.size()))
      return bad(what, str_cat("node ", node, " names skin ", nd.skin, ", which does not exist"));
    const tinygltf::Mesh& mesh = m.meshes[static_cast<std::size_t>(nd.mesh)];
    for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
      if (!is_surface_primitive(mesh.primitives[p])) {
        ++skipped;
        continue;
      }
      const std::string where = str_cat(what, ": mesh ", nd.mesh, " (\"", mesh.name, "\") primitive ", p);
      auto prim = read_gltf_primitive(doc, nd.mesh, static_cast<int>(p), out.vertices_left(), out.faces_left(), where);
      if (!prim.ok()) return prim.status();
      if (auto st = add_primitive(node, *prim, where,
                                  str_cat(mesh.name.empty() ? nd.name : mesh.name,
                                          mesh.primitives.size() > 1 ? str_cat("#", p) : ""),
                                  GltfSource{node, nd.mesh, static_cast<int>(p)});
          !st.ok())
        return st;
    }
    return absl::OkStatus();
  }

  absl::Status add_primitive(int node, const PrimitiveData& prim, std::string_view where, std::string name,
                             GltfSource source) {
    const tinygltf::Node& nd = doc.model.nodes[static_cast<std::size_t>(node)];
    const Eigen::Matrix4d& node_world = scene.world[static_cast<std::size_t>(node)];
    const bool skinned = nd.skin >= 0 && !prim.joints.empty();
    Matrix3Xf world;
    BindInfluences inf;
    if (skinned) {
      auto& cached = skin_cache[static_cast<std::size_t>(nd.skin)];
      if (!cached) {
        auto mats = skinning_matrices(doc.model, scene, nd.skin, what);
        if (!mats.ok()) return mats.status();
        cached = std::move(*mats);
      }
      auto influences = primitive_influences(prim, cached->size(), where);
      if (!influences.ok()) return influences.status();
      inf = std::move(*influences);
      std::int64_t zero = 0;
      world = bind_pose_positions(prim.positions, inf, *cached, node_world, &zero);
      unweighted += zero;
    } else {
      world = transform_positions(prim.positions, node_world);
    }
    auto offset = out.add_part(std::move(name), std::move(world), prim.triangles, source);
    if (!offset.ok()) return offset.status();

    if (skinned) {
      const auto& joints = doc.model.skins[static_cast<std::size_t>(nd.skin)].joints;
      for (std::int64_t v = 0; v < inf.vertices(); ++v)
        for (std::int64_t e = inf.offsets[static_cast<std::size_t>(v)]; e < inf.offsets[static_cast<std::size_t>(v) + 1]; ++e) {
          const int bone = bones.of_node[static_cast<std::size_t>(joints[static_cast<std::size_t>(inf.slots[static_cast<std::size_t>(e)])])];
          out.add_weight(*offset + v, bone, inf.weights[static_cast<std::size_t>(e)]);
        }
    } else if (const int bone = nearest_bone(scene, bones, node); bone >= 0) {
      for (Eigen::Index v = 0; v < prim.positions.cols(); ++v) out.add_weight(*offset + v, bone, 1.0f);
    } else if (!bones.bones.empty()) {
      unweighted += prim.positions.cols();
    }
    return absl::OkStatus();
  }
};

}  // namespace

absl::StatusOr<RiggedAsset> import_gltf_document(const GltfDocument& doc, const std::string& source,
                                                 const ImportLimits& limits) {
  const tinygltf::Model& m = doc.model;
  auto scene = build_gltf_scene(m, source, limits);
  if (!scene.ok()) return scene.status();
  auto bones = collect_bones(m, *scene, limits, source);
  if (!bones.ok()) return bones.status();

  AssetBuilder out(source, doc.binary ? "glb" : "gltf", limits);
  for (const auto& w : doc.warnings) out.warn(w);
  out.set_skin_count(static_cast<int>(m.skins.size()));
  Importer imp{doc, *scene, *bones, out, source, {}, 0, 0};
  imp.skin_cache.resize(m.skins.size());
  for (int node : scene->order)
    if (auto st = imp.add_node(node); !st.ok()) return st;
  if (imp.skipped > 0) out.warn(str_cat(imp.skipped, " point/line primitives skipped (no surface)"));
  if (imp.unweighted > 0) out.warn(str_cat(imp.unweighted, " vertices have no skin weights"));

  std::vector<std::string> vrm_warnings;
  const VrmHumanoid vrm = read_vrm_humanoid(doc.json, static_cast<int>(m.nodes.size()), vrm_warnings);
  for (auto& w : vrm_warnings) out.warn(std::move(w));
  std::vector<HumanoidBone> humanoid;
  for (const auto& [name, node] : vrm.bones) {
    const int bone = bones->of_node[static_cast<std::size_t>(node)];
    if (bone < 0) {
      out.warn(str_cat("VRM humanoid bone \"", name, "\" is node ", node, ", which is not a skin joint; ignored"));
      continue;
    }
    humanoid.push_back({name, bone});
  }
  auto asset = out.finish(std::move(bones->bones), std::move(humanoid));
  if (asset.ok() && vrm.version > 0) asset->format = "vrm";
  return asset;
}

absl::StatusOr<RiggedAsset> import_gltf(std::string_view bytes, const std::optional<std::string>& base_dir,
                                        const std::string& source, const ImportLimits& limits) {
  try {
    auto doc = load_gltf_document(bytes, base_dir, source, limits);
    if (!doc.ok()) return doc.status();
    return import_gltf_document(*doc, source, limits);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(str_cat(source, ": out of memory while importing"));
  }
}

}  // namespace autorig::mesh
