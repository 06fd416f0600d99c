#include "server/mesh_validation.h"

#include "core/mesh/gltf_rig_export.h"
#include "core/mesh/import.h"
#include "core/predict/rig_input.h"
#include "proto/convert/predict_options.h"
#include "core/rig/skeleton.h"
#include "server/status_macros.h"

#include <absl/strings/str_cat.h>

#include <cmath>

namespace autorig::server {
namespace v1 = ::autorig::v1;
namespace {

constexpr int kJointFloats = 3 * rig::kNumJoints;

absl::Status invalid(const std::string& field, const std::string& problem) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", problem));
}

absl::Status validate_joints(const v1::PredictRequest& request) {
  if (request.joints_size() == 0) return absl::OkStatus();
  if (request.joints_size() != kJointFloats)
    return invalid("joints", absl::StrCat(request.joints_size(), " floats; expected 66 (22 joints × xyz) or none"));
  for (int i = 0; i < request.joints_size(); ++i)
    if (!std::isfinite(request.joints(i))) return invalid("joints", absl::StrCat("value ", i, " is not finite"));
  return absl::OkStatus();
}

void copy_asset(const mesh::RiggedAsset& asset, v1::MeshArrays& mesh) {
  // Matrix3X storage is column-major: x0 y0 z0 x1 … as the proto wants.
  mesh.mutable_vertices()->Assign(asset.vertices.data(), asset.vertices.data() + asset.vertices.size());
  mesh.mutable_faces()->Assign(asset.faces.data(), asset.faces.data() + asset.faces.size());
}

}  // namespace

absl::Status validate_mesh_arrays(const v1::MeshArrays& mesh, const ServerConfig& config, const std::string& field) {
  if (mesh.vertices_size() % 3 != 0)
    return invalid(field + ".vertices", absl::StrCat(mesh.vertices_size(), " floats is not a multiple of 3"));
  if (mesh.faces_size() % 3 != 0)
    return invalid(field + ".faces", absl::StrCat(mesh.faces_size(), " indices is not a multiple of 3"));
  const std::int64_t vertex_count = mesh.vertices_size() / 3, face_count = mesh.faces_size() / 3;
  // Counts and geometry by the rigger's own rule (core/predict/rig_input.h), so what is
  // admitted is what the worker can rig.
  const Eigen::Map<const mesh::Matrix3Xf> vertices(mesh.vertices().data(), 3, vertex_count);
  const Eigen::Map<const mesh::Matrix3Xi> faces(mesh.faces().data(), 3, face_count);
  const predict::RigInputLimits limits{.max_vertices = config.max_vertices,
                                       .max_faces = config.max_faces,
                                       .sample_points = config.sample_points};
  const absl::StatusOr<mesh::Normalization> frame = predict::check_rig_vertices(vertices, limits);
  if (!frame.ok()) return invalid(field + ".vertices", std::string(frame.status().message()));
  if (absl::Status st = predict::check_rig_faces(vertices, faces, *frame, limits); !st.ok())
    return invalid(field + ".faces", std::string(st.message()));
  return absl::OkStatus();
}

absl::StatusOr<DecodedPredict> decode_predict_request(const v1::PredictRequest& request, const ServerConfig& config,
                                                      const sandbox::SandboxLimits* sandbox) {
  if (request.request_id().size() > 128) return invalid("request_id", "longer than 128 bytes");
  AR_RETURN_IF_ERROR(validate_joints(request));
  AR_RETURN_IF_ERROR(convert::check_predict_options(request.options(), "options"));
  DecodedPredict decoded;
  v1::PredictItem& item = decoded.item;
  item.set_request_id(request.request_id());
  item.mutable_joints()->CopyFrom(request.joints());
  *item.mutable_options() = request.options();
  switch (request.mesh().source_case()) {
    case v1::MeshInput::kFile: {
      const v1::MeshFile& file = request.mesh().file();
      if (file.data().empty()) return invalid("mesh.file.data", "empty");
      mesh::ImportLimits limits;
      limits.max_vertices = config.max_vertices;
      limits.max_faces = config.max_faces;
      limits.max_bones = config.max_bones;
      limits.max_file_bytes = config.max_message_bytes;
      limits.max_decoded_bytes = config.max_decoded_bytes;
      if (sandbox != nullptr) limits = sandbox::sandboxed(std::move(limits), *sandbox);
      const std::string source = file.format_hint().empty() ? "mesh.file" : absl::StrCat("mesh.file (", file.format_hint(), ")");
      absl::StatusOr<mesh::RiggedAsset> asset = mesh::import_asset_bytes(file.data(), file.format_hint(), limits, source);
      if (!asset.ok()) {
        // Importers answer InvalidArgument, NotFound or Unimplemented; the caller sees the
        // file as a bad argument in every case except an unsupported format, and a sandbox
        // that cannot run (Internal: the server's fault, not the file's).
        if (asset.status().code() == absl::StatusCode::kUnimplemented ||
            asset.status().code() == absl::StatusCode::kInternal)
          return asset.status();
        return absl::InvalidArgumentError(asset.status().message());
      }
      copy_asset(*asset, *item.mutable_mesh());
      // The worker writes the rigged GLB as this file's own scene (worker_service.proto).
      if (request.options().return_glb() && request.options().output_format() != v1::OUTPUT_FORMAT_FBX &&
          mesh::is_gltf_family(file.data()))
        *item.mutable_source_file() = file;
      decoded.warnings = asset->warnings;
      AR_RETURN_IF_ERROR(validate_mesh_arrays(item.mesh(), config, "mesh.file"));
      break;
    }
    case v1::MeshInput::kArrays:
      AR_RETURN_IF_ERROR(validate_mesh_arrays(request.mesh().arrays(), config, "mesh.arrays"));
      *item.mutable_mesh() = request.mesh().arrays();
      break;
    default:
      return invalid("mesh", "neither file nor arrays is set");
  }
  return decoded;
}

}  // namespace autorig::server
