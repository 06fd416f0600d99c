#include "core/mesh/gltf_scene.h"

#include "core/mesh/gltf_accessor.h"
#include "core/mesh/str_cat.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace autorig::mesh {
namespace {

absl::Status bad(std::string_view what, int node, std::string_view msg) {
  return absl::InvalidArgumentError(str_cat(what, ": node ", node, ": ", msg));
}

bool finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

absl::StatusOr<Eigen::Matrix4d> local_transform(const tinygltf::Node& n, int index, std::string_view what) {
  if (!finite(n.matrix) || !finite(n.translation) || !finite(n.rotation) || !finite(n.scale))
    return bad(what, index, "transform has a NaN or infinite value");
  if (!n.matrix.empty()) {
    if (n.matrix.size() != 16) return bad(what, index, str_cat("matrix has ", n.matrix.size(), " numbers, not 16"));
    return Eigen::Map<const Eigen::Matrix4d>(n.matrix.data());  // glTF matrices are column-major
  }
  if (!n.translation.empty() && n.translation.size() != 3) return bad(what, index, "translation needs 3 numbers");
  if (!n.rotation.empty() && n.rotation.size() != 4) return bad(what, index, "rotation needs 4 numbers");
  if (!n.scale.empty() && n.scale.size() != 3) return bad(what, index, "scale needs 3 numbers");
  Eigen::Affine3d t = Eigen::Affine3d::Identity();
  if (!n.translation.empty()) t.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (!n.rotation.empty()) {
    Eigen::Quaterniond q(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);  // glTF: x y z w
    if (!(q.norm() > 1e-12)) return bad(what, index, "rotation quaternion has zero length");
    t.rotate(q.normalized());
  }
  if (!n.scale.empty()) t.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return t.matrix();
}

}  // namespace

absl::StatusOr<GltfScene> build_gltf_scene(const tinygltf::Model& m, std::string_view what,
                                           const ImportLimits& limits) {
  if (static_cast<std::int64_t>(m.nodes.size()) > limits.max_nodes)
    return absl::InvalidArgumentError(
        str_cat(what, ": ", m.nodes.size(), " nodes, more than the limit of ", limits.max_nodes));
  const int n = static_cast<int>(m.nodes.size());
  GltfScene s;
  s.parent.assign(static_cast<std::size_t>(n), -1);
  s.world.assign(static_cast<std::size_t>(n), Eigen::Matrix4d::Identity());
  for (int i = 0; i < n; ++i)
    for (int c : m.nodes[static_cast<std::size_t>(i)].children) {
      if (c < 0 || c >= n) return bad(what, i, str_cat("child ", c, " does not exist"));
      if (c == i) return bad(what, i, "is its own child");
      if (s.parent[static_cast<std::size_t>(c)] >= 0)
        return bad(what, c, str_cat("has two parents (", s.parent[static_cast<std::size_t>(c)], " and ", i, ")"));
      s.parent[static_cast<std::size_t>(c)] = i;
    }

  std::vector<Eigen::Matrix4d> local(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    auto t = local_transform(m.nodes[static_cast<std::size_t>(i)], i, what);
    if (!t.ok()) return t.status();
    local[static_cast<std::size_t>(i)] = *t;
  }

  // Iterative depth-first walk from every root (no recursion: chains can be long), which
  // computes every world transform once.
  std::vector<int> depth(static_cast<std::size_t>(n), -1);  // −1: not reached
  std::vector<int> stack;
  for (int root = 0; root < n; ++root) {
    if (s.parent[static_cast<std::size_t>(root)] >= 0) continue;
    stack.assign(1, root);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      const int p = s.parent[static_cast<std::size_t>(i)];
      depth[static_cast<std::size_t>(i)] = p >= 0 ? depth[static_cast<std::size_t>(p)] + 1 : 0;
      if (depth[static_cast<std::size_t>(i)] > limits.max_node_depth)
        return bad(what, i, str_cat("lies deeper than the limit of ", limits.max_node_depth, " levels"));
      s.world[static_cast<std::size_t>(i)] =
          (p >= 0 ? s.world[static_cast<std::size_t>(p)] : Eigen::Matrix4d::Identity()) * local[static_cast<std::size_t>(i)];
      s.all_order.push_back(i);
      const auto& ch = m.nodes[static_cast<std::size_t>(i)].children;
      for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);  // keep file order
    }
  }
  for (int i = 0; i < n; ++i)
    if (depth[static_cast<std::size_t>(i)] < 0) return bad(what, i, "is part of a cycle in the node hierarchy");

  std::vector<int> roots;
  int scene = m.defaultScene;
  if (scene < 0 || scene >= static_cast<int>(m.scenes.size())) scene = m.scenes.empty() ? -1 : 0;
  if (scene >= 0) {
    for (int r : m.scenes[static_cast<std::size_t>(scene)].nodes) {
      if (r < 0 || r >= n) return absl::InvalidArgumentError(str_cat(what, ": scene ", scene, " names node ", r, ", which does not exist"));
      roots.push_back(r);
    }
  } else {
    for (int i = 0; i < n; ++i)
      if (s.parent[static_cast<std::size_t>(i)] < 0) roots.push_back(i);
  }
  // The scene's order: each listed subtree depth first, a node already taken (listed twice,
  // or under a node listed before) skipped with its subtree, which it took along.
  std::vector<char> in_order(static_cast<std::size_t>(n), 0);
  for (int r : roots) {
    stack.assign(1, r);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      if (in_order[static_cast<std::size_t>(i)]) continue;
      in_order[static_cast<std::size_t>(i)] = 1;
      s.order.push_back(i);
      const auto& ch = m.nodes[static_cast<std::size_t>(i)].children;
      for (auto it = ch.rbegin(); it != ch.rend(); ++it) stack.push_back(*it);
    }
  }
  return s;
}

absl::StatusOr<std::vector<Eigen::Matrix4d>> skinning_matrices(const tinygltf::Model& m, const GltfScene& scene, int skin,
                                                                std::string_view what) {
  const tinygltf::Skin& s = m.skins[static_cast<std::size_t>(skin)];
  const std::string where = str_cat(what, ": skin ", skin);
  std::vector<Eigen::Matrix4d> out(s.joints.size(), Eigen::Matrix4d::Identity());
  if (s.inverseBindMatrices >= 0) {
    const AccessorSpec spec{"inverseBindMatrices", {TINYGLTF_TYPE_MAT4}, {TINYGLTF_COMPONENT_TYPE_FLOAT},
                            AccessorSpec::Normalized::kForbidden, static_cast<std::int64_t>(s.joints.size())};
    auto ibm = read_accessor_floats(m, s.inverseBindMatrices, spec, where);
    if (!ibm.ok()) return ibm.status();
    if (ibm->cols() != static_cast<Eigen::Index>(s.joints.size()))
      return absl::InvalidArgumentError(str_cat(where, ": ", ibm->cols(), " inverseBindMatrices for ", s.joints.size(), " joints"));
    if (!ibm->allFinite()) return absl::InvalidArgumentError(str_cat(where, ": inverseBindMatrices hold NaN or infinite values"));
    for (std::size_t k = 0; k < s.joints.size(); ++k)
      out[k] = Eigen::Map<const Eigen::Matrix4f>(ibm->col(static_cast<Eigen::Index>(k)).data()).cast<double>();
  }
  for (std::size_t k = 0; k < s.joints.size(); ++k)
    out[k] = scene.world[static_cast<std::size_t>(s.joints[k])] * out[k];
  return out;
}

}  // namespace autorig::mesh
