#include "core/mesh/gltf_rig_export.h"

#include "core/mesh/glb_pack.h"
#include "core/mesh/gltf_document.h"
#include "core/mesh/gltf_import.h"
#include "core/mesh/gltf_primitive.h"
#include "core/mesh/gltf_rig_nodes.h"
#include "core/mesh/gltf_scene.h"
#include "core/mesh/skin_influences.h"
#include "core/mesh/webp_fallback.h"
#include "core/mesh/str_cat.h"
#include "core/rig/name_maps.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <map>
#include <new>

namespace autorig::mesh {
namespace {

using nlohmann::json;
using rig::kNumJoints;

absl::Status invalid(std::string_view source, std::string_view msg) {
  return absl::InvalidArgumentError(str_cat(source, ": rigged export: ", msg));
}

bool is_skin_attribute(const std::string& name) {
  return name.rfind("JOINTS_", 0) == 0 || name.rfind("WEIGHTS_", 0) == 0;
}

void erase_skin_attributes(json& attributes) {
  if (!attributes.is_object()) return;
  for (auto it = attributes.begin(); it != attributes.end();)
    it = is_skin_attribute(it.key()) ? attributes.erase(it) : std::next(it);
}

// Old skins out: skins[], node.skin, JOINTS_n / WEIGHTS_n (also in Draco's attribute map).
void strip_skins(json& doc) {
  doc.erase("skins");
  if (doc.contains("nodes"))
    for (json& node : doc["nodes"]) node.erase("skin");
  if (!doc.contains("meshes")) return;
  for (json& mesh : doc["meshes"]) {
    if (!mesh.contains("primitives")) continue;
    for (json& p : mesh["primitives"]) {
      if (p.contains("attributes")) erase_skin_attributes(p["attributes"]);
      if (p.contains("extensions") && p["extensions"].contains("KHR_draco_mesh_compression"))
        erase_skin_attributes(p["extensions"]["KHR_draco_mesh_compression"]["attributes"]);
    }
  }
}

// The scene that was imported gets the hips as a root (one is made when the file has none).
void add_root(json& doc, const tinygltf::Model& m, const GltfScene& scene, int hips) {
  if (m.scenes.empty()) {
    json roots = json::array();
    for (std::size_t n = 0; n < scene.parent.size(); ++n)
      if (scene.parent[n] < 0) roots.push_back(n);
    roots.push_back(hips);
    doc["scenes"] = json::array({{{"nodes", roots}}});
    doc["scene"] = 0;
    return;
  }
  const int s = m.defaultScene >= 0 && m.defaultScene < static_cast<int>(m.scenes.size()) ? m.defaultScene : 0;
  json& nodes = doc["scenes"][static_cast<std::size_t>(s)]["nodes"];
  if (!nodes.is_array()) nodes = json::array();
  nodes.push_back(hips);
}

bool near(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b, double tol) { return (a - b).cwiseAbs().maxCoeff() <= tol; }

// How a node's vertices reach the world in the bind pose: one matrix for all its parts,
// or none (then the bind-pose positions are baked).
struct Placement {
  bool baked = false;
  Eigen::Matrix4d to_world = Eigen::Matrix4d::Identity();
};

struct Exporter {
  const GltfDocument& doc;
  const GltfScene& scene;
  const RiggedAsset& asset;
  const rig::StandardRig& rig;
  const RiggedSceneOptions& options;
  const std::string& source;
  gltf::GlbWriter& w;
  std::array<Eigen::Vector3d, kNumJoints> joint_world{};
  int first_joint = 0;
  double tolerance = 0;  // positions, in the file's units
  std::vector<std::pair<Eigen::Matrix4d, int>> skins;  // placement → skin index
  RiggedScene out;

  absl::StatusOr<Placement> placement(int node, const std::vector<const MeshPart*>& parts) {
    const tinygltf::Model& m = doc.model;
    const tinygltf::Node& nd = m.nodes[static_cast<std::size_t>(node)];
    Placement p;
    p.to_world = scene.world[static_cast<std::size_t>(node)];
    if (nd.skin < 0) return p;
    auto mats = skinning_matrices(m, scene, nd.skin, source);
    if (!mats.ok()) return mats.status();
    bool chosen = false;
    for (const MeshPart* part : parts) {
      auto prim = read_gltf_primitive(doc, part->gltf.mesh, part->gltf.primitive, part->vertex_count,
                                      INT64_MAX, source);
      if (!prim.ok()) return prim.status();
      // Candidate: the skinning matrix of the first joint in use; every vertex must agree.
      for (std::size_t k = 0; k < prim->joints.size() && !chosen; ++k)
        for (Eigen::Index v = 0; v < prim->positions.cols() && !chosen; ++v)
          for (int c = 0; c < 4 && !chosen; ++c)
            if (prim->weights[k](c, v) > 0 && prim->joints[k](c, v) < mats->size()) {
              p.to_world = (*mats)[prim->joints[k](c, v)];
              chosen = true;
            }
      const Matrix3Xf& world = asset.vertices;
      for (Eigen::Index v = 0; v < prim->positions.cols(); ++v) {
        const Eigen::Vector3d placed =
            (p.to_world * prim->positions.col(v).cast<double>().homogeneous()).head<3>();
        if ((placed - world.col(part->vertex_offset + v).cast<double>()).norm() > tolerance) {
          p.baked = true;
          p.to_world.setIdentity();
          return p;
        }
      }
    }
    return p;
  }

  int skin_for(const Eigen::Matrix4d& to_world) {
    for (const auto& [m, index] : skins)
      if (near(m, to_world, 1e-9 * std::max(1.0, to_world.cwiseAbs().maxCoeff()))) return index;
    const std::vector<float> ibm = inverse_bind_matrices(joint_world, to_world);
    const int accessor = w.add_accessor(w.add_view(ibm.data(), ibm.size() * sizeof(float), 0), gltf::kFloat,
                                        kNumJoints, "MAT4");
    json joints = json::array();
    for (int j = 0; j < kNumJoints; ++j) joints.push_back(first_joint + j);
    json& all = w.json()["skins"];
    const int index = static_cast<int>(all.size());
    all.push_back({{"name", index == 0 ? std::string("autorig") : str_cat("autorig.", index)},
                   {"joints", joints},
                   {"inverseBindMatrices", accessor},
                   {"skeleton", first_joint}});
    skins.emplace_back(to_world, index);
    return index;
  }

  absl::Status add_weights(json& attributes, const MeshPart& part) {
    const Matrix3Xf vertices = asset.vertices.middleCols(part.vertex_offset, part.vertex_count);
    const MatrixXf skin = rig.skin.middleCols(part.vertex_offset, part.vertex_count);
    const Matrix3Xf joints = rig.joints;
    auto inf = top_influences(skin, options.max_influences, vertices, joints);
    if (!inf.ok()) return invalid(source, std::string(inf.status().message()));
    for (int set = 0; 4 * set < options.max_influences; ++set) add_influence_set(w, attributes, *inf, set, false);
    out.truncated_vertices += inf->truncated;
    out.unweighted_vertices += inf->unweighted;
    out.max_dropped_weight = std::max(out.max_dropped_weight, inf->max_dropped);
    return absl::OkStatus();
  }

  // A primitive the networks did not see (points, lines): every vertex to the hips.
  void bind_to_hips(json& attributes, const tinygltf::Primitive& p) {
    const auto pos = p.attributes.find("POSITION");
    if (pos == p.attributes.end() || pos->second < 0 ||
        pos->second >= static_cast<int>(doc.model.accessors.size()))
      return;
    Influences inf;
    inf.slots = 1;
    inf.vertices = static_cast<std::int64_t>(doc.model.accessors[static_cast<std::size_t>(pos->second)].count);
    inf.joints.assign(static_cast<std::size_t>(inf.vertices), 0);
    inf.weights.assign(static_cast<std::size_t>(inf.vertices), 1.f);
    add_influence_set(w, attributes, inf, 0, false);
  }

  void bake_positions(json& attributes, const MeshPart& part) {
    const Matrix3Xf v = asset.vertices.middleCols(part.vertex_offset, part.vertex_count);
    const Eigen::Vector3f lo = v.rowwise().minCoeff(), hi = v.rowwise().maxCoeff();
    const int view = w.add_view(v.data(), sizeof(float) * static_cast<std::size_t>(v.size()), gltf::kArrayBuffer);
    attributes["POSITION"] = w.add_accessor(view, gltf::kFloat, v.cols(), "VEC3", json::array({lo.x(), lo.y(), lo.z()}),
                                            json::array({hi.x(), hi.y(), hi.z()}));
  }

  absl::Status rig_node(int node, const std::vector<const MeshPart*>& parts, std::vector<char>& mesh_taken) {
    json& doc_json = w.json();
    int mesh = doc.model.nodes[static_cast<std::size_t>(node)].mesh;
    const int original_mesh = mesh;
    if (mesh_taken[static_cast<std::size_t>(mesh)]) {  // instanced: this node gets its own copy
      json copy = doc_json["meshes"][static_cast<std::size_t>(mesh)];
      mesh = static_cast<int>(doc_json["meshes"].size());
      doc_json["meshes"].push_back(std::move(copy));
      doc_json["nodes"][static_cast<std::size_t>(node)]["mesh"] = mesh;
    } else {
      mesh_taken[static_cast<std::size_t>(mesh)] = 1;
    }
    auto place = placement(node, parts);
    if (!place.ok()) return place.status();
    if (place->baked)
      out.warnings.push_back(str_cat("node ", node, " (\"", doc.model.nodes[static_cast<std::size_t>(node)].name,
                                     "\") was not in its bind pose: its bind-pose positions were written; its "
                                     "normals, tangents and morph targets keep the old frame"));
    const auto& prims = doc.model.meshes[static_cast<std::size_t>(original_mesh)].primitives;
    for (std::size_t p = 0; p < prims.size(); ++p) {
      json& attributes = doc_json["meshes"][static_cast<std::size_t>(mesh)]["primitives"][p]["attributes"];
      const auto part = std::find_if(parts.begin(), parts.end(),
                                     [&](const MeshPart* q) { return q->gltf.primitive == static_cast<int>(p); });
      if (part == parts.end()) {
        bind_to_hips(attributes, prims[p]);
        continue;
      }
      if (auto st = add_weights(attributes, **part); !st.ok()) return st;
      if (place->baked) bake_positions(attributes, **part);
    }
    doc_json["nodes"][static_cast<std::size_t>(node)]["skin"] = skin_for(place->to_world);
    return absl::OkStatus();
  }
};

// VRM: the humanoid table names the new joints; bones outside the 22 leave it.
void retarget_vrm(json& doc, int first_joint) {
  if (!doc.contains("extensions") || !doc["extensions"].is_object()) return;
  json& ext = doc["extensions"];
  int head = first_joint;
  for (int j = 0; j < kNumJoints; ++j)
    if (rig::vrm_bone_name(j) == "head") head = first_joint + j;
  if (ext.contains("VRMC_vrm") && ext["VRMC_vrm"].is_object()) {
    json bones = json::object();
    for (int j = 0; j < kNumJoints; ++j) bones[std::string(rig::vrm_bone_name(j))] = {{"node", first_joint + j}};
    ext["VRMC_vrm"]["humanoid"]["humanBones"] = std::move(bones);
  }
  if (ext.contains("VRM") && ext["VRM"].is_object()) {
    json bones = json::array();
    for (int j = 0; j < kNumJoints; ++j)
      bones.push_back({{"bone", std::string(rig::vrm_bone_name(j))}, {"node", first_joint + j}, {"useDefaultValues", true}});
    ext["VRM"]["humanoid"]["humanBones"] = std::move(bones);
    if (ext["VRM"].contains("firstPerson") && ext["VRM"]["firstPerson"].is_object())
      ext["VRM"]["firstPerson"]["firstPersonBone"] = head;
  }
}

// A minimal VRM 1.0 extension; retarget_vrm fills the humanoid.  meta's required fields only.
void add_vrm_extension(json& doc, const std::string& name) {
  doc["extensions"]["VRMC_vrm"] = {
      {"specVersion", "1.0"},
      {"meta",
       {{"name", name}, {"authors", {"unknown"}}, {"licenseUrl", "https://vrm.dev/licenses/1.0/"}}},
      {"humanoid", {{"humanBones", json::object()}}}};
  json& used = doc["extensionsUsed"];
  if (!used.is_array()) used = json::array();
  if (std::find(used.begin(), used.end(), "VRMC_vrm") == used.end()) used.push_back("VRMC_vrm");
}

absl::StatusOr<RiggedScene> run(std::string_view input, const std::optional<std::string>& base_dir,
                                const std::string& source, const rig::StandardRig& rig,
                                const RiggedSceneOptions& options, const ImportLimits& limits) {
  if (options.max_influences < 1 || options.max_influences > 8)
    return invalid(source, str_cat("max_influences must be in 1..8, is ", options.max_influences));
  if (!rig.joints.allFinite()) return invalid(source, "a joint position is NaN or infinite");
  auto doc = load_gltf_document(input, base_dir, source, limits);
  if (!doc.ok()) return doc.status();
  auto asset = import_gltf_document(*doc, source, limits);
  if (!asset.ok()) return asset.status();
  if (rig.skin.rows() != kNumJoints || rig.skin.cols() != asset->vertex_count())
    return invalid(source, str_cat("the skin is ", rig.skin.rows(), " x ", rig.skin.cols(), "; the file's ",
                                   asset->vertex_count(), " vertices want 22 x ", asset->vertex_count()));
  auto scene = build_gltf_scene(doc->model, source, limits);
  if (!scene.ok()) return scene.status();

  gltf::GlbWriter w;
  RiggedScene result;
  if (auto st = repack_document(*doc, base_dir, limits.max_file_bytes - static_cast<std::int64_t>(input.size()), w,
                                result.warnings, source);
      !st.ok())
    return st;
  json& out = w.json();
  strip_skins(out);
  out["skins"] = json::array();
  if (!out.contains("nodes")) out["nodes"] = json::array();
  out["asset"]["generator"] = "autorig";

  const bool input_vrm =
      out.contains("extensions") && (out["extensions"].contains("VRM") || out["extensions"].contains("VRMC_vrm"));
  if (options.vrm && !input_vrm) add_vrm_extension(out, options.vrm_name);
  const bool vrm = input_vrm || options.vrm;
  Exporter ex{*doc, *scene, *asset, rig, options, source, w, {}, 0, 0, {}, std::move(result)};
  ex.first_joint = static_cast<int>(out["nodes"].size());
  ex.joint_world = add_joint_nodes(out["nodes"], rig, export_joint_names(vrm ? JointNaming::kVrm : options.naming));
  add_root(out, doc->model, *scene, ex.first_joint);
  const Eigen::Vector3f extent = asset->vertices.rowwise().maxCoeff() - asset->vertices.rowwise().minCoeff();
  ex.tolerance = 1e-4 * static_cast<double>(extent.norm()) + 1e-7;

  // Parts in import order, grouped by the node that draws them.
  std::vector<int> node_order;
  std::map<int, std::vector<const MeshPart*>> parts_of;
  for (const MeshPart& part : asset->parts) {
    if (part.gltf.node < 0) return invalid(source, "a part has no glTF source");
    auto& list = parts_of[part.gltf.node];
    if (list.empty()) node_order.push_back(part.gltf.node);
    list.push_back(&part);
  }
  std::vector<char> mesh_taken(doc->model.meshes.size(), 0);
  for (int node : node_order)
    if (auto st = ex.rig_node(node, parts_of[node], mesh_taken); !st.ok()) return st;
  if (vrm) retarget_vrm(out, ex.first_joint);
  if (options.png_texture_fallback)
    if (auto st = add_webp_png_fallbacks(*doc, w, limits.max_decoded_bytes, ex.out.warnings, source); !st.ok()) return st;

  auto glb = w.finish();
  if (!glb.ok()) return glb.status();
  ex.out.glb = std::move(*glb);
  return std::move(ex.out);
}

}  // namespace

bool is_gltf_family(std::string_view bytes) {
  if (bytes.substr(0, 4) == "glTF") return true;
  const auto first = bytes.find_first_not_of(" \t\r\n\xEF\xBB\xBF");
  return first != std::string_view::npos && bytes[first] == '{';
}

absl::StatusOr<RiggedScene> export_rigged_gltf(std::string_view input, const std::optional<std::string>& base_dir,
                                               const std::string& source, const rig::StandardRig& rig,
                                               const RiggedSceneOptions& options, const ImportLimits& limits) {
  try {
    return run(input, base_dir, source, rig, options, limits);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(str_cat(source, ": out of memory while writing the rigged file"));
  } catch (const nlohmann::json::exception& e) {  // a JSON shape the loader tolerated but we cannot edit
    return invalid(source, str_cat("unexpected glTF structure: ", e.what()));
  }
}

}  // namespace autorig::mesh
