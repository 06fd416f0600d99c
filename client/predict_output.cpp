#include "client/predict_output.h"

#include "client/service_client.h"

#include "core/mesh/competition_export.h"
#include "core/mesh/import.h"
#include "core/mesh/normalize.h"
#include "core/rig/skeleton.h"

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace autorig::client {

namespace fs = std::filesystem;

nlohmann::json response_summary(const autorig::v1::PredictResponse& r) {
  nlohmann::json joints = nlohmann::json::array();
  for (int j = 0; j + 2 < r.joints_size(); j += 3) joints.push_back({r.joints(j), r.joints(j + 1), r.joints(j + 2)});
  nlohmann::json warnings = nlohmann::json::array();
  for (const auto& w : r.warnings()) warnings.push_back(w);
  return {{"request_id", r.request_id()},
          {"vertices", r.skin().vertex_count()},
          {"skin_top_k", r.skin().k()},
          {"batch_size", r.batch_size()},
          {"model", {{"skeleton_model_id", r.model().skeleton_model_id()}, {"skin_model_id", r.model().skin_model_id()}}},
          {"timings",
           {{"decode_seconds", r.timings().decode_seconds()},
            {"queue_seconds", r.timings().queue_seconds()},
            {"compute_seconds", r.timings().compute_seconds()},
            {"total_seconds", r.timings().total_seconds()}}},
          {"joints", joints},
          {"joint_names", std::vector<std::string>(r.joint_names().begin(), r.joint_names().end())},
          {"parents", std::vector<int>(r.parents().begin(), r.parents().end())},
          {"glb_bytes", r.glb().size()},
          {"warnings", warnings}};
}

rig::StandardRig rig_from_response(const autorig::v1::PredictResponse& r, std::int64_t vertex_count) {
  if (r.joints_size() != 3 * rig::kNumJoints)
    throw CommandError(exit_code::kFailure, "the response holds " + std::to_string(r.joints_size()) +
                                                " joint values, expected 66");
  rig::StandardRig out;
  for (int j = 0; j < rig::kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) out.joints(c, j) = r.joints(3 * j + c);
  const auto& s = r.skin();
  const std::int64_t k = s.k();
  if (static_cast<std::int64_t>(s.vertex_count()) != vertex_count)
    throw CommandError(exit_code::kFailure, "the response's skin has " + std::to_string(s.vertex_count()) +
                                                " vertices, the mesh " + std::to_string(vertex_count));
  if (k < 1 || s.joints_size() != vertex_count * k || s.weights_size() != vertex_count * k)
    throw CommandError(exit_code::kFailure, "the response's skin is not vertex_count x k influences");
  out.skin = mesh::MatrixXf::Zero(rig::kNumJoints, vertex_count);  // 22 × V
  for (std::int64_t v = 0; v < vertex_count; ++v)
    for (std::int64_t i = 0; i < k; ++i) {
      const auto e = static_cast<int>(v * k + i);
      const std::uint32_t joint = s.joints(e);
      if (joint >= static_cast<std::uint32_t>(rig::kNumJoints))
        throw CommandError(exit_code::kFailure, "the response's skin names joint " + std::to_string(joint));
      out.skin(joint, v) += s.weights(e);
    }
  return out;
}

void write_bytes(const std::string& path, std::string_view bytes) {
  const fs::path p(path);
  if (p.has_parent_path()) fs::create_directories(p.parent_path());
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!f) throw CommandError(exit_code::kFailure, tmp + ": cannot write");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw CommandError(exit_code::kFailure, path + ": cannot write: " + ec.message());
}

void write_competition_layout(const std::string& dir, const autorig::v1::PredictResponse& response,
                              std::string_view mesh_bytes, std::string_view format_hint) {
  auto asset = mesh::import_asset_bytes(mesh_bytes, format_hint, {}, std::string(format_hint));
  if (!asset.ok())
    throw CommandError(exit_code::kInvalidInput, "cannot import the mesh here: " + std::string(asset.status().message()));
  rig::StandardRig rig = rig_from_response(response, asset->vertex_count());
  // Both into the competition's cube, with the transform of the vertices.
  mesh::Normalization n;
  try {
    n = mesh::fit_normalization(asset->vertices);
  } catch (const std::invalid_argument& e) {
    throw CommandError(exit_code::kInvalidInput, std::string("cannot normalize the mesh: ") + e.what());
  }
  const mesh::Matrix3Xf vertices = n.apply(asset->vertices);  // 3 × V
  const mesh::Matrix3Xf joints = n.apply(rig.joints);          // 3 × 22
  rig.joints = joints;
  if (auto st = mesh::write_competition_prediction(dir, rig, vertices); !st.ok())
    throw CommandError(exit_code::kFailure, dir + ": " + std::string(st.message()));
}

}  // namespace autorig::client
