#include "core/train/sample.h"

#include "core/mesh/normalize.h"
#include "core/mesh/sampler.h"
#include "core/rig/skeleton.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace autorig::train {
namespace {

std::uint64_t mix64(std::uint64_t z) {  // splitmix64's finalizer
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

void shuffle(std::vector<int>& v, nn::Rng& rng) {
  for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[rng.below(i)]);
}

// Joint columns and skin rows swapped left ↔ right.
rig::JointMatrix mirror_joint_columns(const rig::JointMatrix& j) {
  rig::JointMatrix out;
  for (int k = 0; k < rig::kNumJoints; ++k) out.col(rig::mirror_joint(k)) = j.col(k);
  return out;
}

}  // namespace

std::uint64_t sample_seed(std::uint64_t seed, std::int64_t epoch, std::int64_t slot) {
  return mix64(mix64(mix64(seed) ^ static_cast<std::uint64_t>(epoch)) ^ static_cast<std::uint64_t>(slot));
}

nn::IndexVec mirror_partners(const mesh::Matrix3Xf& points, const Eigen::Vector3f& origin,
                             const Eigen::Vector3f& normal, double tolerance) {
  const nn::Index n = points.cols();
  nn::IndexVec out(static_cast<std::size_t>(n), -1);
  const float tol2 = static_cast<float>(tolerance * tolerance);
  for (nn::Index i = 0; i < n; ++i) {
    const Eigen::Vector3f p = points.col(i);
    const Eigen::Vector3f r = p - 2.0f * (p - origin).dot(normal) * normal;
    float best = std::numeric_limits<float>::infinity();
    nn::Index arg = -1;
    for (nn::Index k = 0; k < n; ++k) {
      const float d = (points.col(k) - r).squaredNorm();
      if (d < best) best = d, arg = k;
    }
    if (best <= tol2) out[static_cast<std::size_t>(i)] = arg;
  }
  return out;
}

Sample make_sample(const Character& c, const SampleRequest& req, nn::Rng& rng) {
  Sample s;
  s.synthetic = c.synthetic;
  const mesh::Matrix3Xf* verts = &c.vertices;
  mesh::Matrix3Xf work;  // the augmented copy, when there is one
  rig::JointMatrix joints = c.joints;
  bool mirrored = false, changed = false;
  Eigen::Vector3f normal = Eigen::Vector3f::UnitX();  // the symmetry plane's normal

  auto repose = [&](double angle_deg, bool root) {
    nn::Mat<float> rot = rig::random_pose_degrees(angle_deg, rng);
    if (!root) rot.leftCols(3).setIdentity();
    work = rig::skin_vertices(*verts, c.skin, joints, rot);
    joints = rig::posed_joints(joints, rot);
    verts = &work;
    changed = true;
  };
  if (req.repose_angle_deg > 0) repose(req.repose_angle_deg, false);
  if (const AugmentConfig* a = req.augment) {
    // Drawn only when enabled, so configs without it keep their streams.
    if (a->proportion_probability > 0 && rng.uniform() < a->proportion_probability) {
      std::array<float, rig::kNumJoints> scales;
      scales.fill(1.0f);
      scales[rig::kHead] = static_cast<float>(rng.uniform(0.9, a->head_scale_max));
      const auto arms = static_cast<float>(rng.uniform(a->limb_scale_min, a->limb_scale_max));
      const auto legs = static_cast<float>(rng.uniform(a->limb_scale_min, a->limb_scale_max));
      for (int j : {rig::kLUpperArm, rig::kRUpperArm}) scales[static_cast<std::size_t>(j)] = arms;
      for (int j : {rig::kLUpperLeg, rig::kRUpperLeg}) scales[static_cast<std::size_t>(j)] = legs;
      const nn::Mat<float> pose = rig::part_scale_pose(scales);
      work = rig::skin_vertices(*verts, c.skin, joints, pose);
      joints = rig::posed_joints(joints, pose);
      verts = &work;
      changed = true;
    }
    if (rng.uniform() < a->repose_probability) repose(a->repose_angle_deg, a->repose_root);
    if (rng.uniform() < a->mirror_probability) {
      if (verts != &work) work = *verts, verts = &work;
      work.row(0) *= -1.0f;
      joints.row(0) *= -1.0f;
      joints = mirror_joint_columns(joints);
      mirrored = changed = true;
    }
    if (rng.uniform() < a->rotate_probability) {
      const double t = rng.uniform(-a->rotate_max_deg, a->rotate_max_deg) * std::numbers::pi / 180.0;
      Eigen::Matrix3f r = Eigen::AngleAxisf(static_cast<float>(t), Eigen::Vector3f::UnitY()).toRotationMatrix();
      if (verts != &work) work = *verts, verts = &work;
      work = r * work;
      joints = r * joints;
      normal = r * normal;
      changed = true;
    }
    if (rng.uniform() < a->scale_probability) {
      Eigen::Vector3f k;
      for (int i = 0; i < 3; ++i) k[i] = static_cast<float>(rng.uniform(a->scale_min, a->scale_max));
      if (verts != &work) work = *verts, verts = &work;
      work = k.asDiagonal() * work;
      joints = k.asDiagonal() * joints;
      normal = (normal.array() / k.array()).matrix().normalized();  // planes map by S⁻ᵀ
      changed = true;
    }
  }
  if (changed) {
    const mesh::Normalization n = mesh::fit_normalization(work);
    n.apply_in_place(work);
    n.apply_in_place(joints);
  }

  mesh::SamplerOptions opt;
  opt.num_samples = req.points;
  opt.vertex_samples = req.vertex_samples;
  opt.face_weighting = req.area_squared ? mesh::FaceWeighting::kAreaSquared : mesh::FaceWeighting::kArea;
  mesh::SampledCloud cloud = mesh::sample_mixed(*verts, c.faces, &c.skin, opt, rng);
  s.points = std::move(cloud.points);
  s.skin = std::move(cloud.skin);
  s.joints = joints;
  auto mirror_rows = [](mesh::MatrixXf& skin) {
    mesh::MatrixXf m(skin.rows(), skin.cols());
    for (int k = 0; k < rig::kNumJoints; ++k) m.row(rig::mirror_joint(k)) = skin.row(k);
    skin = std::move(m);
  };
  if (mirrored) mirror_rows(s.skin);

  if (req.mirror_tolerance >= 0)
    s.mirror = mirror_partners(s.points, joints.col(rig::kRootJoint), normal, req.mirror_tolerance);
  if (req.vertex_poses > 0) {
    s.poses.resize(3, 3 * rig::kNumJoints * req.vertex_poses);
    for (int q = 0; q < req.vertex_poses; ++q)
      s.poses.middleCols(3 * rig::kNumJoints * q, 3 * rig::kNumJoints) =
          rig::random_pose_degrees(req.vertex_angle_deg, rng);
  }
  if (req.keep_vertices >= 0) {
    const nn::Index v = verts->cols();
    const nn::Index k = (req.keep_vertices == 0 || req.keep_vertices >= v) ? v : req.keep_vertices;
    s.vertices.resize(3, k);
    s.vertex_skin.resize(rig::kNumJoints, k);
    for (nn::Index i = 0; i < k; ++i) {
      const nn::Index src = i * v / k;  // evenly strided: deterministic, no draw
      s.vertices.col(i) = verts->col(src);
      s.vertex_skin.col(i) = c.skin.col(src);
    }
    if (mirrored) mirror_rows(s.vertex_skin);
  }
  if (req.keep_surface) {
    s.surface_vertices = *verts;
    s.surface_faces = c.faces;
  }
  // Test-time resampling (core/predict/cloud_ensemble.h): more clouds of the same body, drawn
  // last so that every other draw is the one-cloud sample's.
  if (req.clouds > 1) {
    const nn::Index n = s.points.cols();
    mesh::Matrix3Xf points(3, n * req.clouds);
    mesh::MatrixXf skin(s.skin.rows(), n * req.clouds);
    points.leftCols(n) = s.points;
    skin.leftCols(n) = s.skin;
    for (int k = 1; k < req.clouds; ++k) {
      mesh::SampledCloud more = mesh::sample_mixed(*verts, c.faces, &c.skin, opt, rng);
      if (mirrored) mirror_rows(more.skin);
      points.middleCols(k * n, n) = more.points;
      skin.middleCols(k * n, n) = more.skin;
    }
    s.points = std::move(points);
    s.skin = std::move(skin);
    if (req.mirror_tolerance >= 0)
      s.mirror = mirror_partners(s.points, joints.col(rig::kRootJoint), normal, req.mirror_tolerance);
  }
  return s;
}

EpochPlan plan_epoch(int real, int synthetic, double synthetic_ratio, std::uint64_t seed,
                     std::int64_t epoch, int batch_size, int steps_per_epoch, bool drop_last) {
  if (batch_size < 1) throw std::invalid_argument("plan_epoch: batch_size < 1");
  nn::Rng rng(sample_seed(seed ^ 0x5EEDF00Dull, epoch, -1));
  std::vector<int> synth_pool(static_cast<std::size_t>(synthetic));
  for (int i = 0; i < synthetic; ++i) synth_pool[static_cast<std::size_t>(i)] = real + i;
  std::size_t synth_next = synth_pool.size();  // forces a shuffle on first use
  auto next_synthetic = [&] {
    if (synth_next == synth_pool.size()) shuffle(synth_pool, rng), synth_next = 0;
    return synth_pool[synth_next++];
  };
  auto one_pass = [&] {
    std::vector<int> pass;
    for (int i = 0; i < real; ++i) pass.push_back(i);
    int extra = synthetic;
    if (real > 0)
      extra = synthetic > 0 && synthetic_ratio > 0
                  ? static_cast<int>(std::llround(real * synthetic_ratio / (1.0 - synthetic_ratio)))
                  : 0;
    for (int i = 0; i < extra; ++i) pass.push_back(next_synthetic());
    shuffle(pass, rng);
    return pass;
  };
  EpochPlan plan;
  plan.order = one_pass();
  if (plan.order.empty()) return plan;
  if (steps_per_epoch > 0) {
    const std::size_t want = static_cast<std::size_t>(steps_per_epoch) * static_cast<std::size_t>(batch_size);
    while (plan.order.size() < want) {
      const auto more = one_pass();
      plan.order.insert(plan.order.end(), more.begin(), more.end());
    }
    plan.order.resize(want);
  }
  const auto n = static_cast<std::int64_t>(plan.order.size());
  plan.steps = drop_last ? n / batch_size : (n + batch_size - 1) / batch_size;
  plan.order.resize(static_cast<std::size_t>(drop_last ? plan.steps * batch_size : n));
  return plan;
}

Batch make_batch(const std::vector<const Sample*>& samples) {
  Batch b;
  b.size = static_cast<nn::Index>(samples.size());
  if (samples.empty()) return b;
  const nn::Index n = samples[0]->points.cols();
  const nn::Index j = rig::kNumJoints;
  b.points.resize(3, b.size * n);
  b.skin.resize(j, b.size * n);
  b.joints.resize(3, b.size * j);
  bool mirror = true, poses = true;
  for (const Sample* s : samples) {
    if (s->points.cols() != n) throw std::invalid_argument("make_batch: samples differ in point count");
    mirror = mirror && !s->mirror.empty();
    poses = poses && s->poses.cols() > 0 && s->poses.cols() == samples[0]->poses.cols();
  }
  const nn::Index pose_cols = poses ? samples[0]->poses.cols() : 0;
  if (poses) b.poses.resize(3, pose_cols * b.size);
  if (mirror) b.mirror.reserve(static_cast<std::size_t>(b.size * n));
  for (nn::Index i = 0; i < b.size; ++i) {
    const Sample& s = *samples[static_cast<std::size_t>(i)];
    b.points.middleCols(i * n, n) = s.points;
    b.skin.middleCols(i * n, n) = s.skin;
    b.joints.middleCols(i * j, j) = s.joints;
    if (mirror) b.mirror.insert(b.mirror.end(), s.mirror.begin(), s.mirror.end());
    if (poses) b.poses.middleCols(i * pose_cols, pose_cols) = s.poses;
  }
  return b;
}

}  // namespace autorig::train
