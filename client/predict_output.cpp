#include "client/predict_output.h"

#include "client/service_client.h"

#include "core/mesh/competition_export.h"
#include "core/mesh/import.h"
#include "core/rig/skeleton.h"
#include "proto/convert/predict_layout.h"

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
  absl::StatusOr<rig::StandardRig> rig = convert::rig_from_response(r, vertex_count);
  if (!rig.ok()) throw CommandError(exit_code::kFailure, std::string(rig.status().message()));
  return std::move(*rig);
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
  (void)rig_from_response(response, asset->vertex_count());  // a response that does not fit: kFailure
  absl::StatusOr<convert::CompetitionLayout> layout = convert::competition_layout(response, asset->vertices);
  if (!layout.ok()) throw CommandError(exit_code::kInvalidInput, std::string(layout.status().message()));
  if (auto st = mesh::write_competition_prediction(dir, layout->rig, layout->vertices); !st.ok())
    throw CommandError(exit_code::kFailure, dir + ": " + std::string(st.message()));
}

}  // namespace autorig::client
