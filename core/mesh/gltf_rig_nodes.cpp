#include "core/mesh/gltf_rig_nodes.h"

#include <cstdint>

namespace autorig::mesh {

using nlohmann::json;
using rig::kNumJoints;

std::array<Eigen::Vector3d, kNumJoints> add_joint_nodes(json& nodes, const rig::StandardRig& rig,
                                                        const std::array<std::string, kNumJoints>& names) {
  const int first = static_cast<int>(nodes.size());
  std::array<Eigen::Vector3d, kNumJoints> world{};
  std::array<json, kNumJoints> children;
  for (int j = 0; j < kNumJoints; ++j) children[j] = json::array();
  for (int j = 1; j < kNumJoints; ++j) children[rig::kParents[j]].push_back(first + j);
  for (int j = 0; j < kNumJoints; ++j) {
    const int p = rig::kParents[j];
    const Eigen::Vector3d here = rig.joints.col(j).cast<double>();
    const Eigen::Vector3d parent = p < 0 ? Eigen::Vector3d::Zero() : world[p];
    const Eigen::Vector3f local = (here - parent).cast<float>();
    world[j] = parent + local.cast<double>();
    json node = {{"name", names[static_cast<std::size_t>(j)]},
                 {"translation", json::array({local.x(), local.y(), local.z()})}};
    if (!children[j].empty()) node["children"] = children[j];
    nodes.push_back(std::move(node));
  }
  return world;
}

std::vector<float> inverse_bind_matrices(const std::array<Eigen::Vector3d, kNumJoints>& world,
                                         const Eigen::Matrix4d& mesh_to_world) {
  std::vector<float> out(16 * kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) {
    Eigen::Matrix4d ibm = mesh_to_world;
    ibm.block<3, 1>(0, 3) -= world[static_cast<std::size_t>(j)];  // translate(−w) · M
    const Eigen::Matrix4f f = ibm.cast<float>();
    std::copy(f.data(), f.data() + 16, out.begin() + 16 * j);
  }
  return out;
}

void add_influence_set(gltf::GlbWriter& w, json& attributes, const Influences& inf, int set, bool ushort_joints) {
  const auto V = inf.vertices;
  std::vector<float> weights(static_cast<std::size_t>(V * 4), 0.f);
  std::vector<std::uint16_t> joints(static_cast<std::size_t>(V * 4), 0);
  for (std::int64_t v = 0; v < V; ++v)
    for (int s = 0; s < 4; ++s) {
      const int slot = 4 * set + s;
      if (slot >= inf.slots) break;
      weights[static_cast<std::size_t>(v * 4 + s)] = inf.weight(v, slot);
      joints[static_cast<std::size_t>(v * 4 + s)] = inf.joint(v, slot);
    }
  int jview = 0;
  if (ushort_joints) {
    jview = w.add_view(joints.data(), joints.size() * sizeof(std::uint16_t), gltf::kArrayBuffer);
  } else {
    const std::vector<std::uint8_t> bytes(joints.begin(), joints.end());  // 22 joints fit a byte
    jview = w.add_view(bytes.data(), bytes.size(), gltf::kArrayBuffer);
  }
  const std::string suffix = "_" + std::to_string(set);
  attributes["JOINTS" + suffix] =
      w.add_accessor(jview, ushort_joints ? gltf::kUnsignedShort : gltf::kUnsignedByte, V, "VEC4");
  const int wview = w.add_view(weights.data(), weights.size() * sizeof(float), gltf::kArrayBuffer);
  attributes["WEIGHTS" + suffix] = w.add_accessor(wview, gltf::kFloat, V, "VEC4");
}

}  // namespace autorig::mesh
