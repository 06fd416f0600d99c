// Shared pieces of the worker tests: small meshes, tiny models and their checkpoints.
#pragma once

#include "autorig/v1/worker_service.pb.h"
#include "core/mesh/asset.h"
#include "core/models/model.h"
#include "core/nn/checkpoint.h"
#include "tests/models/tiny_model.h"
#include "worker/job_observer.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace autorig::worker::testing {

// Lease flags a test sets by hand: cancel requested, lease lost.
class FakeFlags final : public LeaseFlags {
 public:
  bool cancel_requested() const override { return cancel; }
  bool lost() const override { return lost_; }
  void mark_lost() override { lost_ = true; }
  bool cancel = false, lost_ = false;
};

// A file's bytes ("" when it cannot be read).
inline std::string read_all(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A closed ellipsoid, `rings` × `slices` quads plus two poles, standing on y = 0 with the
// given height (a person-sized blob: predictions need no real humanoid here).
inline mesh::RiggedAsset ellipsoid_mesh(int rings, int slices, float height, float x_offset = 0) {
  mesh::RiggedAsset a;
  const int V = rings * slices + 2;
  a.vertices.resize(3, V);
  const float pi = 3.14159265358979f;
  a.vertices.col(0) = Eigen::Vector3f(x_offset, height, 0);
  a.vertices.col(V - 1) = Eigen::Vector3f(x_offset, 0, 0);
  for (int r = 0; r < rings; ++r) {
    const float phi = pi * static_cast<float>(r + 1) / static_cast<float>(rings + 1);
    for (int s = 0; s < slices; ++s) {
      const float theta = 2 * pi * static_cast<float>(s) / static_cast<float>(slices);
      a.vertices.col(1 + r * slices + s) =
          Eigen::Vector3f(x_offset + 0.25f * height * std::sin(phi) * std::cos(theta),
                          0.5f * height * (1 + std::cos(phi)), 0.1f * height * std::sin(phi) * std::sin(theta));
    }
  }
  std::vector<Eigen::Vector3i> faces;
  const auto at = [&](int r, int s) { return 1 + r * slices + (s % slices); };
  for (int s = 0; s < slices; ++s) {
    faces.emplace_back(0, at(0, s + 1), at(0, s));
    faces.emplace_back(V - 1, at(rings - 1, s), at(rings - 1, s + 1));
  }
  for (int r = 0; r + 1 < rings; ++r)
    for (int s = 0; s < slices; ++s) {
      faces.emplace_back(at(r, s), at(r, s + 1), at(r + 1, s));
      faces.emplace_back(at(r, s + 1), at(r + 1, s + 1), at(r + 1, s));
    }
  a.faces.resize(3, static_cast<Eigen::Index>(faces.size()));
  for (std::size_t f = 0; f < faces.size(); ++f) a.faces.col(static_cast<Eigen::Index>(f)) = faces[f];
  return a;
}

inline v1::MeshArrays to_arrays(const mesh::RiggedAsset& a) {
  v1::MeshArrays m;
  m.mutable_vertices()->Add(a.vertices.data(), a.vertices.data() + a.vertices.size());
  m.mutable_faces()->Add(a.faces.data(), a.faces.data() + a.faces.size());
  return m;
}

using autorig::testing::tiny_model;  // tests/models/tiny_model.h

inline void write_checkpoint(const std::string& path, const models::ModelConfig& config) {
  nn::CheckpointData data;
  nlohmann::json j;
  to_json(j, config);
  data.model_config = j;
  if (models::model_kind(config.model) == models::ModelKind::kSkeleton)
    nn::capture_model(models::make_skeleton_model<float>(config)->params(), data);
  else
    nn::capture_model(models::make_skin_model<float>(config)->params(), data);
  if (absl::Status s = nn::save_checkpoint(path, data); !s.ok()) throw std::runtime_error(std::string(s.message()));
}

}  // namespace autorig::worker::testing
