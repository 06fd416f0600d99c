#include "client/evaluate_files.h"

#include "client/template_rig.h"

#include "core/mesh/import.h"
#include "core/mesh/normalize.h"
#include "core/nn/rng.h"
#include "core/nn/thread_pool.h"
#include "core/predict/rigger.h"
#include "core/rig/map_rig.h"
#include "core/rig/metrics.h"
#include "core/rig/posing.h"
#include "core/rig/skeleton.h"

#include <algorithm>
#include <array>
#include <stdexcept>

namespace autorig::client {
namespace {

using JointFound = std::array<bool, rig::kNumJoints>;

// The nearest found ancestor of every joint (itself when found; -1 when none is).
std::array<int, rig::kNumJoints> found_ancestors(const JointFound& found) {
  std::array<int, rig::kNumJoints> to{};
  for (int j = 0; j < rig::kNumJoints; ++j) {
    int a = j;
    while (a >= 0 && !found[static_cast<std::size_t>(a)]) a = rig::kParents[static_cast<std::size_t>(a)];
    to[static_cast<std::size_t>(j)] = a;
  }
  return to;
}

// 22 × V: rows of missing joints added to their nearest found ancestor's row, then zeroed.
Eigen::MatrixXf fold_missing(const Eigen::MatrixXf& skin, const JointFound& found) {
  const auto to = found_ancestors(found);
  Eigen::MatrixXf out = Eigen::MatrixXf::Zero(skin.rows(), skin.cols());
  for (int j = 0; j < rig::kNumJoints; ++j)
    if (const int a = to[static_cast<std::size_t>(j)]; a >= 0) out.row(a) += skin.row(j);
  return out;
}

// 3 × (found joints).
rig::Points3f found_columns(const rig::JointMatrix& joints, const JointFound& found) {
  rig::Points3f out(3, std::count(found.begin(), found.end(), true));
  for (int j = 0, k = 0; j < rig::kNumJoints; ++j)
    if (found[static_cast<std::size_t>(j)]) out.col(k++) = joints.col(j);
  return out;
}

}  // namespace

nlohmann::json evaluate_files(const EvaluateFilesOptions& o) {
  if (o.files.empty()) throw std::invalid_argument("evaluate: no --character file");
  if (!o.template_joints && (o.skeleton_path.empty() || o.skin_path.empty()))
    throw std::invalid_argument("evaluate: --character needs --skeleton and --skin checkpoints (or --template)");
  nn::ThreadPool pool(std::max(1, o.threads));
  predict::RiggerOptions rigger_options;
  rigger_options.mirror_average = o.mirror_average;
  rigger_options.clouds = o.clouds;
  rigger_options.section_centring.joints = o.centre_joints;
  rigger_options.transfer.max_influences = o.max_influences;
  rigger_options.transfer.min_weight = o.min_weight;
  absl::StatusOr<std::unique_ptr<predict::Rigger>> rigger =
      o.template_joints ? std::make_unique<predict::Rigger>(std::make_unique<TemplateSkeleton>(*o.template_joints),
                                                            std::make_unique<NearestBoneSkin>(), &pool, rigger_options)
                        : predict::Rigger::from_checkpoints(o.skeleton_path, o.skin_path, &pool, rigger_options);
  if (!rigger.ok()) throw std::runtime_error("evaluate: " + std::string(rigger.status().message()));

  nlohmann::json characters = nlohmann::json::array();
  double sum_j2j = 0, sum_skin = 0, sum_vertex = 0;
  for (const std::string& file : o.files) {
    auto asset = mesh::import_asset(file);
    if (!asset.ok()) throw std::invalid_argument("evaluate: " + file + ": " + std::string(asset.status().message()));
    if (!asset->rigged()) throw std::invalid_argument("evaluate: " + file + ": no rig to score against");
    rig::StandardRig truth = rig::map_to_standard(*asset);
    JointFound found;
    found.fill(true);
    for (const std::string& name : truth.missing)
      for (int j = 0; j < rig::kNumJoints; ++j)
        if (name == rig::kJointNames[static_cast<std::size_t>(j)]) found[static_cast<std::size_t>(j)] = false;

    if (o.repose_deg > 0) {  // the validation's re-pose: a fixed-seed draw, root upright
      nn::Rng rng(o.pose_seed);
      nn::Mat<float> rotations = rig::random_pose_degrees(o.repose_deg, rng);
      rotations.leftCols(3).setIdentity();
      rig::repose(*asset, truth, rotations);
    }
    predict::RigRequest request;
    request.vertices = &asset->vertices;
    request.faces = &asset->faces;
    auto results = (*rigger)->rig(std::span<const predict::RigRequest>(&request, 1));
    if (!results.ok()) throw std::invalid_argument("evaluate: " + file + ": " + std::string(results.status().message()));
    const rig::StandardRig& predicted = results->front().rig;

    // Everything into the competition's cube of this mesh (3 × V, 3 × 22).
    const mesh::Normalization n = mesh::fit_normalization(asset->vertices);
    const mesh::Matrix3Xf vertices = n.apply(asset->vertices);
    const rig::JointMatrix gt_joints = n.apply(truth.joints), pred_joints = n.apply(predicted.joints);
    const Eigen::MatrixXf pred_skin = fold_missing(predicted.skin, found);  // 22 × V
    const double j2j = rig::j2j(found_columns(pred_joints, found), found_columns(gt_joints, found));
    const double skin = rig::skin_l1(pred_skin, truth.skin);
    const double vertex = rig::vertex_loss_metric(vertices, pred_skin, pred_joints, truth.skin, gt_joints);
    sum_j2j += j2j, sum_skin += skin, sum_vertex += vertex;
    characters.push_back({{"file", file},
                          {"vertices", asset->vertex_count()},
                          {"missing_joints", truth.missing},
                          {"j2j", j2j},
                          {"skin_l1", skin},
                          {"vertex_loss", vertex}});
  }
  const double count = static_cast<double>(o.files.size());
  return {{"models", o.template_joints ? nlohmann::json("template") : nlohmann::json({o.skeleton_path, o.skin_path})},
          {"repose_deg", o.repose_deg},
          {"characters", characters},
          {"mean", {{"j2j", sum_j2j / count}, {"skin_l1", sum_skin / count}, {"vertex_loss", sum_vertex / count}}}};
}

}  // namespace autorig::client
