#include "core/mesh/glb_export.h"

#include "core/mesh/glb_writer.h"
#include "core/mesh/gltf_rig_nodes.h"
#include "core/mesh/skin_influences.h"
#include "core/mesh/vertex_normals.h"
#include "core/rig/name_maps.h"

#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <vector>

namespace autorig::mesh {
namespace {

using nlohmann::json;
using rig::kNumJoints;

// Mixamo's names carry the "mixamorig:" namespace its downloads use.
const std::array<std::string, kNumJoints>& mixamo_names() {
  static const std::array<std::string, kNumJoints> names = [] {
    std::array<std::string, kNumJoints> n;
    for (int j = 0; j < kNumJoints; ++j) n[static_cast<std::size_t>(j)] = "mixamorig:" + std::string(rig::mixamo_bone_name(j));
    return n;
  }();
  return names;
}

absl::Status invalid(const std::string& msg) {
  return absl::InvalidArgumentError("export_glb: " + msg);
}

template <class M>
bool all_finite(const M& m) {
  return m.array().isFinite().all();
}

absl::Status check_inputs(const RiggedAsset& g, const rig::StandardRig& rig,
                          const GlbExportOptions& o) {
  const auto V = g.vertex_count();
  if (V == 0) return invalid("the mesh has no vertices");
  if (g.face_count() == 0) return invalid("the mesh has no faces");
  if (V > std::int64_t{0xFFFFFFFE}) return invalid("more vertices than unsigned int indices reach");
  if (!all_finite(g.vertices)) return invalid("a vertex position is NaN or infinite");
  if (g.faces.size() > 0 && (g.faces.minCoeff() < 0 || g.faces.maxCoeff() >= V))
    return invalid("a face index is outside [0, " + std::to_string(V) + ")");
  if (!all_finite(rig.joints)) return invalid("a joint position is NaN or infinite");
  if (rig.skin.rows() != kNumJoints || rig.skin.cols() != V)
    return invalid("the skin is " + std::to_string(rig.skin.rows()) + " x " +
                   std::to_string(rig.skin.cols()) + ", expected 22 x " + std::to_string(V));
  if (o.max_influences < 1 || o.max_influences > 8)
    return invalid("max_influences must be in 1..8, is " + std::to_string(o.max_influences));
  if (o.normals != nullptr) {
    if (o.normals->cols() != V)
      return invalid("there are " + std::to_string(o.normals->cols()) + " normals for " +
                     std::to_string(V) + " vertices");
    if (!all_finite(*o.normals)) return invalid("a normal is NaN or infinite");
  }
  return absl::OkStatus();
}

json vec3(const Eigen::Vector3f& v) { return json::array({v.x(), v.y(), v.z()}); }

// Unit normals to write: the caller's (normalized; a zero one becomes +Z) or computed.
Matrix3Xf unit_normals(const RiggedAsset& g, const GlbExportOptions& o) {
  if (o.normals == nullptr) return vertex_normals(g.vertices, g.faces);
  Matrix3Xf n = *o.normals;
  for (Eigen::Index v = 0; v < n.cols(); ++v) {
    const double len = n.col(v).cast<double>().norm();
    n.col(v) = len > 0 ? (n.col(v).cast<double>() / len).cast<float>().eval()
                       : Eigen::Vector3f::UnitZ();
  }
  return n;
}

}  // namespace

std::string_view export_joint_name(int joint, JointNaming naming) {
  if (joint < 0 || joint >= kNumJoints) return {};
  const auto j = static_cast<std::size_t>(joint);
  switch (naming) {
    case JointNaming::kVrm: return rig::vrm_bone_name(joint);
    case JointNaming::kMixamo: return mixamo_names()[j];
    case JointNaming::kStandard: return rig::kJointNames[j];
  }
  return {};
}

std::array<std::string, kNumJoints> export_joint_names(JointNaming naming) {
  std::array<std::string, kNumJoints> names;
  for (int j = 0; j < kNumJoints; ++j) names[static_cast<std::size_t>(j)] = std::string(export_joint_name(j, naming));
  return names;
}

absl::StatusOr<GlbExport> export_glb(const RiggedAsset& g, const rig::StandardRig& rig,
                                     const GlbExportOptions& o) {
  if (auto st = check_inputs(g, rig, o); !st.ok()) return st;
  const auto V = g.vertex_count();
  const Matrix3Xf joint_positions = rig.joints;
  auto inf = top_influences(rig.skin, o.max_influences, g.vertices, joint_positions);
  if (!inf.ok()) return invalid(std::string(inf.status().message()));

  gltf::GlbWriter w;
  json& doc = w.json();
  json attributes = json::object();

  // POSITION: Matrix3Xf is column-major, i.e. x y z of each vertex in a row.
  {
    const Eigen::Vector3f lo = g.vertices.rowwise().minCoeff(), hi = g.vertices.rowwise().maxCoeff();
    const int view = w.add_view(g.vertices.data(), sizeof(float) * 3 * static_cast<std::size_t>(V),
                                gltf::kArrayBuffer);
    attributes["POSITION"] = w.add_accessor(view, gltf::kFloat, V, "VEC3", vec3(lo), vec3(hi));
  }
  if (o.normals != nullptr || o.compute_normals) {
    const Matrix3Xf n = unit_normals(g, o);
    const int view = w.add_view(n.data(), sizeof(float) * 3 * static_cast<std::size_t>(V),
                                gltf::kArrayBuffer);
    attributes["NORMAL"] = w.add_accessor(view, gltf::kFloat, V, "VEC3");
  }
  for (int set = 0; 4 * set < o.max_influences; ++set)
    add_influence_set(w, attributes, *inf, set, o.joints_as_ushort);

  // Indices: unsigned short while every index stays below 65535 (glTF reserves the maximum
  // value of the type for primitive restart), unsigned int beyond.
  int indices = 0;
  {
    const auto n = static_cast<std::size_t>(g.faces.size());
    if (V <= 65535) {
      std::vector<std::uint16_t> idx(n);
      for (std::size_t i = 0; i < n; ++i) idx[i] = static_cast<std::uint16_t>(g.faces.data()[i]);
      indices = w.add_accessor(w.add_view(idx.data(), n * 2, gltf::kElementArrayBuffer),
                               gltf::kUnsignedShort, static_cast<std::int64_t>(n), "SCALAR");
    } else {
      std::vector<std::uint32_t> idx(g.faces.data(), g.faces.data() + n);
      indices = w.add_accessor(w.add_view(idx.data(), n * 4, gltf::kElementArrayBuffer),
                               gltf::kUnsignedInt, static_cast<std::int64_t>(n), "SCALAR");
    }
  }

  json nodes = json::array();
  nodes.push_back({{"name", o.mesh_name}, {"mesh", 0}, {"skin", 0}});
  const auto world = add_joint_nodes(nodes, rig, export_joint_names(o.naming));

  const std::vector<float> ibm = inverse_bind_matrices(world);  // joints unrotated: translations
  const int ibm_accessor = w.add_accessor(w.add_view(ibm.data(), ibm.size() * sizeof(float), 0),
                                          gltf::kFloat, kNumJoints, "MAT4");

  json joints = json::array();
  for (int j = 0; j < kNumJoints; ++j) joints.push_back(1 + j);
  doc["nodes"] = std::move(nodes);
  doc["skins"] = json::array(
      {{{"name", "standard22"}, {"joints", joints}, {"inverseBindMatrices", ibm_accessor},
        {"skeleton", 1}}});
  doc["meshes"] = json::array(
      {{{"name", o.mesh_name},
        {"primitives", json::array({{{"attributes", attributes}, {"indices", indices}, {"mode", 4}}})}}});
  doc["scenes"] = json::array({{{"nodes", json::array({0, 1})}}});
  doc["scene"] = 0;

  auto bytes = w.finish();
  if (!bytes.ok()) return bytes.status();
  GlbExport out;
  out.glb = std::move(*bytes);
  out.truncated_vertices = inf->truncated;
  out.unweighted_vertices = inf->unweighted;
  out.max_dropped_weight = inf->max_dropped;
  return out;
}

absl::StatusOr<GlbExport> write_glb(const std::string& path, const RiggedAsset& geometry,
                                    const rig::StandardRig& rig, const GlbExportOptions& options) {
  auto out = export_glb(geometry, rig, options);
  if (!out.ok()) return out.status();
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) {
    const std::string msg = path + ": cannot open for writing: " + std::strerror(errno);
    return errno == ENOENT ? absl::NotFoundError(msg) : absl::PermissionDeniedError(msg);
  }
  f.write(out->glb.data(), static_cast<std::streamsize>(out->glb.size()));
  f.close();
  if (!f) return absl::InternalError(path + ": write failed: " + std::strerror(errno));
  return out;
}

}  // namespace autorig::mesh
