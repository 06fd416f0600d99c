#include "worker/predict_response.h"

#include "core/mesh/fbx_export.h"
#include "core/mesh/glb_export.h"
#include "core/mesh/gltf_rig_export.h"
#include "core/mesh/skin_influences.h"
#include "core/rig/skeleton.h"
#include "proto/convert/predict_options.h"

#include <absl/strings/str_cat.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace autorig::worker {
namespace {

using Clock = std::chrono::steady_clock;

mesh::JointNaming naming_of(v1::JointNaming naming) {
  return naming == v1::JOINT_NAMING_MIXAMO ? mesh::JointNaming::kMixamo : mesh::JointNaming::kVrm;
}

using convert::glb_influences_of;
using convert::skin_top_k_of;

// `file` (the caller's own, or the merged GLB) with the rig added.  The server imported the
// caller's file within its limits and sent its vertices; the same import here must give the
// same vertices, so the limits only need to admit what the server already admitted.
absl::StatusOr<mesh::RiggedScene> rigged_scene(std::string_view file, const v1::PredictItem& item,
                                               const rig::StandardRig& rig) {
  mesh::ImportLimits limits;
  limits.max_vertices = std::max<std::int64_t>(limits.max_vertices, item.mesh().vertices_size() / 3);
  limits.max_faces = std::max<std::int64_t>(limits.max_faces, item.mesh().faces_size() / 3);
  limits.max_file_bytes = std::max<std::int64_t>(limits.max_file_bytes, static_cast<std::int64_t>(file.size()));
  limits.max_bones = 65535;
  limits.max_decoded_bytes = std::int64_t{4} << 30;
  mesh::RiggedSceneOptions o;
  o.naming = naming_of(item.options().naming());
  o.max_influences = glb_influences_of(item.options());
  o.png_texture_fallback = item.options().png_texture_fallback();
  o.vrm = item.options().vrm();
  return mesh::export_rigged_gltf(file, std::nullopt, item.request_id(), rig, o, limits);
}

}  // namespace

absl::StatusOr<ItemMesh> item_mesh(const v1::PredictItem& item) {
  const auto& v = item.mesh().vertices();
  const auto& f = item.mesh().faces();
  if (v.empty()) return absl::InvalidArgumentError("mesh.vertices is empty");
  if (v.size() % 3 != 0)
    return absl::InvalidArgumentError(absl::StrCat("mesh.vertices has ", v.size(), " floats, not a multiple of 3"));
  if (f.size() % 3 != 0)
    return absl::InvalidArgumentError(absl::StrCat("mesh.faces has ", f.size(), " indices, not a multiple of 3"));
  ItemMesh out;
  const Eigen::Index V = v.size() / 3, F = f.size() / 3;
  out.vertices = Eigen::Map<const mesh::Matrix3Xf>(v.data(), 3, V);
  if (!out.vertices.allFinite()) return absl::InvalidArgumentError("mesh.vertices has a NaN or infinite value");
  out.faces = Eigen::Map<const mesh::Matrix3Xi>(f.data(), 3, F);
  if (F > 0 && (out.faces.minCoeff() < 0 || out.faces.maxCoeff() >= V))
    return absl::InvalidArgumentError(absl::StrCat("mesh.faces has an index outside [0, ", V, ")"));
  if (!item.joints().empty()) {
    if (item.joints_size() != 3 * rig::kNumJoints)
      return absl::InvalidArgumentError(
          absl::StrCat("joints has ", item.joints_size(), " floats; expected ", 3 * rig::kNumJoints));
    predict::JointMatrix joints = Eigen::Map<const predict::JointMatrix>(item.joints().data());
    if (!joints.allFinite()) return absl::InvalidArgumentError("joints has a NaN or infinite value");
    out.joints = joints;
  }
  return out;
}

absl::Status check_options(const v1::PredictOptions& options) { return convert::check_predict_options(options, "options"); }

absl::StatusOr<v1::PredictResponse> build_response(const v1::PredictItem& item, const ItemMesh& mesh,
                                                   const predict::RigResult& result,
                                                   const ResponseContext& context) {
  const auto t0 = Clock::now();
  const v1::PredictOptions& options = item.options();
  if (absl::Status s = check_options(options); !s.ok()) return s;
  const rig::StandardRig& rig = result.rig;

  v1::PredictResponse response;
  response.set_request_id(item.request_id());
  // 3 × 22 column-major is x0 y0 z0 x1 … already.
  response.mutable_joints()->Add(rig.joints.data(), rig.joints.data() + rig.joints.size());
  for (int j = 0; j < rig::kNumJoints; ++j) {
    response.add_parents(rig::kParents[static_cast<std::size_t>(j)]);
    response.add_joint_names(std::string(mesh::export_joint_name(j, naming_of(options.naming()))));
  }

  const Eigen::Index V = mesh.vertices.cols();
  if (rig.skin.rows() == rig::kNumJoints && rig.skin.cols() == V) {
    const mesh::Matrix3Xf joint_positions = rig.joints;
    absl::StatusOr<mesh::Influences> top =
        mesh::top_influences(rig.skin, skin_top_k_of(options), mesh.vertices, joint_positions);
    if (!top.ok()) return top.status();
    v1::SparseSkin* skin = response.mutable_skin();
    skin->set_vertex_count(static_cast<std::uint32_t>(V));
    skin->set_k(static_cast<std::uint32_t>(top->slots));
    skin->mutable_joints()->Reserve(static_cast<int>(top->joints.size()));
    for (std::uint16_t j : top->joints) skin->add_joints(j);
    skin->mutable_weights()->Add(top->weights.begin(), top->weights.end());
    if (top->unweighted > 0)
      response.add_warnings(absl::StrCat(top->unweighted, " vertices had no skin weight and were bound to their nearest joint"));
  } else {
    response.add_warnings("no skin model: skin weights were not predicted");
  }

  const bool fbx = options.output_format() == v1::OUTPUT_FORMAT_FBX;
  if (options.return_glb() && rig.skin.cols() != V)
    return absl::FailedPreconditionError("return_glb needs skin weights, and no skin model is serving");
  if (options.return_glb() && item.has_source_file() && !fbx) {
    absl::StatusOr<mesh::RiggedScene> scene = rigged_scene(item.source_file().data(), item, rig);
    if (!scene.ok()) return scene.status();
    for (std::string& w : scene->warnings) response.add_warnings(std::move(w));
    response.set_glb(std::move(scene->glb));
  } else if (options.return_glb()) {
    mesh::RiggedAsset geometry;
    geometry.source = item.request_id();
    geometry.vertices = mesh.vertices;
    geometry.faces = mesh.faces;
    mesh::GlbExportOptions glb_options;
    glb_options.naming = naming_of(options.naming());
    glb_options.max_influences = glb_influences_of(options);
    absl::StatusOr<mesh::GlbExport> glb = mesh::export_glb(geometry, rig, glb_options);
    if (!glb.ok()) return glb.status();
    if (fbx) {  // the merged mesh and the joints (core/mesh/fbx_export.h)
      absl::StatusOr<std::string> file = mesh::glb_to_fbx(glb->glb, item.request_id());
      if (!file.ok()) return file.status();
      response.set_fbx(std::move(*file));
    } else if (options.vrm()) {  // through the scene exporter, which writes the humanoid table
      absl::StatusOr<mesh::RiggedScene> scene = rigged_scene(glb->glb, item, rig);
      if (!scene.ok()) return scene.status();
      response.set_glb(std::move(scene->glb));
    } else {
      response.set_glb(std::move(glb->glb));
    }
  }

  *response.mutable_model() = context.model;
  if (mesh.joints) response.mutable_model()->clear_skeleton_model_id();
  response.set_batch_size(context.batch_size);
  const double own = std::chrono::duration<double>(Clock::now() - t0).count();
  const double network_share =
      result.timings.network_seconds / static_cast<double>(std::max<std::size_t>(context.share_size, 1));
  response.mutable_timings()->set_compute_seconds(result.timings.prepare_seconds + network_share +
                                                  result.timings.transfer_seconds + own);
  return response;
}

v1::PredictItemResult error_result(const std::string& request_id, const absl::Status& status) {
  v1::PredictItemResult r;
  r.set_request_id(request_id);
  r.set_error_code(static_cast<int>(status.code()));
  r.set_error_message(std::string(status.message()));
  return r;
}

}  // namespace autorig::worker
