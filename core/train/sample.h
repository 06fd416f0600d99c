// One training or validation sample from a Character: augmentation, then the competition's
// normalization and mixed point sampling (DESIGN.md "Conventions inherited"), and batches.
//
// Order (each step with its own probability, all draws from the sample's Rng):
//   1. re-pose: the competition's random pose (up to repose_angle_deg per joint; the root
//      upright unless repose_root), mesh by LBS with the true skin, joints by FK;
//   2. mirror: x → −x, joints and skin rows swapped left/right (kMirrorJoint);
//   3. rotation about the vertical axis y, uniform in ±rotate_max_deg;
//   4. per-axis scale jitter in [scale_min, scale_max];
//   then, if anything changed the geometry, normalization again (so the cloud spans
//   [−1, 1] on its longest axis as the competition's inputs do), and sampling.
// Every step draws its coin from the sample's Rng (its parameters only when it fires), and
// the sampler draws after all of them.
#pragma once

#include "core/mesh/asset.h"
#include "core/nn/rng.h"
#include "core/nn/tensor.h"
#include "core/rig/posing.h"
#include "core/train/dataset.h"
#include "core/train/train_config.h"

#include <cstdint>
#include <vector>

namespace autorig::train {

struct Sample {
  mesh::Matrix3Xf points;   // 3 × N, normalized
  mesh::MatrixXf skin;      // 22 × N, true skin at the points
  rig::JointMatrix joints;  // 3 × 22, normalized
  // Mirror partner of each point within the sample (−1: none within the tolerance); only
  // filled when asked (symmetric skin loss).
  nn::IndexVec mirror;
  // Poses for the vertex loss: 3 × (3·22·P), pose q at columns 3·22·q; empty when not asked.
  nn::Mat<float> poses;
  // Validation only: a subset of the mesh's vertices and their true skin (skin_l1 and
  // vertex_loss are measured on vertices, like the competition).
  mesh::Matrix3Xf vertices;    // 3 × V'
  mesh::MatrixXf vertex_skin;  // 22 × V'
  // With SampleRequest::keep_surface: the whole mesh as sampled (normalized, augmented).
  mesh::Matrix3Xf surface_vertices;  // 3 × V
  mesh::Matrix3Xi surface_faces;     // 3 × F
  bool synthetic = false;
};

struct SampleRequest {
  const AugmentConfig* augment = nullptr;  // null: no augmentation
  int points = 1024, vertex_samples = 512;
  bool area_squared = true;
  double mirror_tolerance = -1;  // < 0: no mirror indices
  int vertex_poses = 0;          // > 0: draw this many poses of vertex_angle_deg
  double vertex_angle_deg = 30;
  int keep_vertices = -1;  // ≥ 0: keep this many vertices (0 = all) in Sample::vertices
  bool keep_surface = false;  // Sample::surface_vertices / surface_faces
  double repose_angle_deg = 0;  // validation re-posing (> 0), root upright, always applied
  // > 1: points and skin hold this many independent clouds of `points` each, 3 × (K·N)
  // (test-time resampling, core/predict/cloud_ensemble.h).
  int clouds = 1;
};

// The seed of sample `slot` of `epoch` (a hash, so sharding cannot change a sample).
std::uint64_t sample_seed(std::uint64_t seed, std::int64_t epoch, std::int64_t slot);

Sample make_sample(const Character& c, const SampleRequest& request, nn::Rng& rng);

// Mirror partner of every point about the plane through `origin` with unit `normal`: the
// nearest point to its reflection, if closer than `tolerance`; else −1.  points 3 × N.
nn::IndexVec mirror_partners(const mesh::Matrix3Xf& points, const Eigen::Vector3f& origin,
                             const Eigen::Vector3f& normal, double tolerance);

// Which characters an epoch visits, in order.  Real characters once each (shuffled), plus
// synthetic ones so that they make `synthetic_ratio` of the samples (drawn from a shuffle of
// the synthetic pool); with no real character, every synthetic one once.  With
// steps_per_epoch > 0 the list is cycled (fresh shuffles) to steps·batch entries.
struct EpochPlan {
  std::vector<int> order;  // indices into Dataset::train
  std::int64_t steps = 0;  // batches of batch_size (incomplete last batch kept unless drop_last)
};
EpochPlan plan_epoch(int real, int synthetic, double synthetic_ratio, std::uint64_t seed,
                     std::int64_t epoch, int batch_size, int steps_per_epoch, bool drop_last);

// A batch in the network layouts (core/nn/tensor.h).
struct Batch {
  nn::Index size = 0;
  nn::Mat<float> points;  // 3 × (B·N)
  nn::Mat<float> skin;    // 22 × (B·N)
  nn::Mat<float> joints;  // 3 × (B·22)
  nn::IndexVec mirror;    // B·N (empty unless every sample has one)
  nn::Mat<float> poses;   // 3 × (3·22·P·B), sample-major (empty unless every sample has poses)
};
Batch make_batch(const std::vector<const Sample*>& samples);

}  // namespace autorig::train
