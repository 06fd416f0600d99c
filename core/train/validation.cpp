#include "core/train/validation.h"

#include "core/mesh/skin_transfer.h"
#include "core/predict/section_centring.h"
#include "core/predict/test_time.h"
#include "core/rig/metrics.h"

#include <array>
#include <memory>
#include <string>

namespace autorig::train {
namespace {

// Metric slots of the reduced sums.
enum Slot { kJ2j, kSkinL1, kVertex, kSkinL1Pred, kVertexPred, kSlots };
// Each group's sums: the kSlots metrics, then one error per joint (config.per_joint_errors).
constexpr int kGroupSlots = kSlots + rig::kNumJoints;
constexpr std::array<const char*, kSlots> kSlotNames = {"j2j", "skin_l1", "vertex_loss",
                                                        "skin_l1_pred_joints", "vertex_loss_pred_joints"};

}  // namespace

std::vector<Sample> make_validation_samples(const std::vector<Character>& characters,
                                            const TrainConfig& config) {
  std::vector<Sample> out;
  out.reserve(characters.size());
  SampleRequest req;
  req.points = config.data.points;
  req.vertex_samples = config.data.vertex_samples;
  req.area_squared = config.data.area_squared;
  req.keep_vertices = config.validation.max_vertices;
  req.repose_angle_deg = config.validation.repose_angle_deg;
  req.clouds = config.validation.clouds;
  req.keep_surface = !config.validation.section_centring.joints.empty();
  for (std::size_t i = 0; i < characters.size(); ++i) {
    nn::Rng rng(sample_seed(config.validation.sample_seed, -1, static_cast<std::int64_t>(i)));
    out.push_back(make_sample(characters[i], req, rng));
  }
  return out;
}

std::map<std::string, double> validate(const std::vector<Sample>& samples, const ValidationModels& m,
                                       TrainMode mode, const ValidationConfig& config, Communicator& comm) {
  // sums[group][slot], counts[group]; group 0 = all, 1 = real, 2 = synthetic.
  std::vector<double> acc(3 * kGroupSlots + 3, 0.0);
  auto add = [&](bool synthetic, int slot, double v) {
    acc[static_cast<std::size_t>(slot)] += v;
    acc[static_cast<std::size_t>((synthetic ? 2 : 1) * kGroupSlots + slot)] += v;
  };
  rig::VertexLossOptions vopt;
  vopt.poses = config.vertex_loss_poses;
  vopt.angle_deg = config.vertex_loss_angle_deg;
  vopt.seed = config.vertex_loss_seed;

  // config.clouds > 1: the samples hold that many clouds each, averaged over by the models.
  const predict::TestTimeModels run(m.skeleton ? m.skeleton : m.eval_skeleton, m.skin, {.clouds = config.clouds});
  models::SkeletonModel<float>* const skel = run.skeleton();
  models::SkinModel<float>* const skin = run.skin();
  std::vector<const Sample*> mine;
  for (std::size_t i = static_cast<std::size_t>(comm.rank()); i < samples.size();
       i += static_cast<std::size_t>(comm.size()))
    mine.push_back(&samples[i]);
  const auto bs = static_cast<std::size_t>(config.batch_size);
  for (std::size_t first = 0; first < mine.size(); first += bs) {
    const std::vector<const Sample*> part(mine.begin() + static_cast<std::ptrdiff_t>(first),
                                          mine.begin() + static_cast<std::ptrdiff_t>(std::min(first + bs, mine.size())));
    const Batch b = make_batch(part);
    const nn::Index n = b.points.cols() / b.size;
    const nn::Index j = rig::kNumJoints;
    nn::Mat<float> pred_joints, pred_skin, pred_skin_on_pred;
    if (skel) pred_joints = skel->forward(b.points, b.size, nn::Mode::kInfer);
    if (skel && !config.section_centring.joints.empty())
      for (nn::Index i = 0; i < b.size; ++i) {
        const Sample& s = *part[static_cast<std::size_t>(i)];
        predict::centre_joints_in_sections(s.surface_vertices, s.surface_faces, pred_joints.middleCols(i * j, j),
                                           config.section_centring);
      }
    if (skin) {
      const nn::Mat<float>& joints_in = mode == TrainMode::kEndToEnd ? pred_joints : b.joints;
      pred_skin = skin->forward(b.points, joints_in, b.size, nn::Mode::kInfer);
      if (mode == TrainMode::kSkin && m.eval_skeleton)
        pred_skin_on_pred = skin->forward(b.points, pred_joints, b.size, nn::Mode::kInfer);
    }
    for (nn::Index i = 0; i < b.size; ++i) {
      const Sample& s = *part[static_cast<std::size_t>(i)];
      const rig::Points3f gt_joints = s.joints;
      rig::Points3f pj;
      if (skel) {
        pj = pred_joints.middleCols(i * j, j);
        add(s.synthetic, kJ2j, rig::j2j(pj, gt_joints));
        if (config.per_joint_errors)
          for (int k = 0; k < rig::kNumJoints; ++k)
            add(s.synthetic, kSlots + k, 0.5 * static_cast<double>((pj.col(k) - gt_joints.col(k)).norm()));
      }
      auto skin_at_vertices = [&](const nn::Mat<float>& point_skin) {
        const mesh::MatrixXf ps = point_skin.middleCols(i * n, n);
        mesh::SkinTransferOptions transfer;
        transfer.max_influences = config.skin_max_influences;
        transfer.min_weight = config.skin_min_weight;
        return mesh::transfer_skin(s.points, ps, s.vertices, transfer);
      };
      switch (mode) {
        case TrainMode::kSkeleton:
          add(s.synthetic, kVertex, rig::vertex_loss_metric(s.vertices, s.vertex_skin, pj, s.vertex_skin, gt_joints, vopt));
          break;
        case TrainMode::kSkin: {
          const mesh::MatrixXf sv = skin_at_vertices(pred_skin);
          add(s.synthetic, kSkinL1, rig::skin_l1(sv, s.vertex_skin));
          add(s.synthetic, kVertex, rig::vertex_loss_metric(s.vertices, sv, gt_joints, s.vertex_skin, gt_joints, vopt));
          if (m.eval_skeleton) {
            const mesh::MatrixXf sp = skin_at_vertices(pred_skin_on_pred);
            add(s.synthetic, kSkinL1Pred, rig::skin_l1(sp, s.vertex_skin));
            add(s.synthetic, kVertexPred, rig::vertex_loss_metric(s.vertices, sp, pj, s.vertex_skin, gt_joints, vopt));
          }
          break;
        }
        case TrainMode::kEndToEnd: {
          const mesh::MatrixXf sv = skin_at_vertices(pred_skin);
          add(s.synthetic, kSkinL1, rig::skin_l1(sv, s.vertex_skin));
          add(s.synthetic, kVertex, rig::vertex_loss_metric(s.vertices, sv, pj, s.vertex_skin, gt_joints, vopt));
          break;
        }
      }
      acc[3 * kGroupSlots] += 1;
      acc[static_cast<std::size_t>(3 * kGroupSlots + (s.synthetic ? 2 : 1))] += 1;
    }
  }
  // Which metrics exist depends on the mode and the models only (a rank without samples
  // must agree with the others).
  std::array<bool, kSlots> used{};
  used[kJ2j] = m.skeleton || m.eval_skeleton;
  used[kSkinL1] = m.skin != nullptr;
  used[kVertex] = true;
  used[kSkinL1Pred] = used[kVertexPred] = mode == TrainMode::kSkin && m.eval_skeleton && m.skin;
  comm.allreduce_sum(std::span<double>(acc));

  std::map<std::string, double> out;
  const double total = acc[3 * kGroupSlots], real = acc[3 * kGroupSlots + 1], synth = acc[3 * kGroupSlots + 2];
  if (total == 0) return out;
  auto put = [&](int slot, const std::string& name) {
    out[name] = acc[static_cast<std::size_t>(slot)] / total;
    if (real > 0 && synth > 0) {
      out["real." + name] = acc[static_cast<std::size_t>(kGroupSlots + slot)] / real;
      out["synthetic." + name] = acc[static_cast<std::size_t>(2 * kGroupSlots + slot)] / synth;
    }
  };
  for (int s = 0; s < kSlots; ++s)
    if (used[static_cast<std::size_t>(s)]) put(s, kSlotNames[static_cast<std::size_t>(s)]);
  if (used[kJ2j] && config.per_joint_errors)
    for (int k = 0; k < rig::kNumJoints; ++k)
      put(kSlots + k, "joint_error." + std::string(rig::kJointNames[static_cast<std::size_t>(k)]));
  out["characters"] = total;
  return out;
}

}  // namespace autorig::train
