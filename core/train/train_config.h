// The trainer's configuration: data, augmentation, model(s), losses, optimizer, schedule,
// validation and checkpoints (every key: docs/training.md).  Parsed from JSON by
// parse_train_config (trainer.h): missing keys keep these defaults; unknown keys and
// out-of-range values are InvalidArgument naming the key ("data.validation_fraction").
#pragma once

#include "core/models/model_config.h"
#include "core/predict/section_centring.h"

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace autorig::train {

// What is trained.
enum class TrainMode {
  kSkeleton,   // a SkeletonModel on points → joints
  kSkin,       // a SkinModel on (points, ground-truth joints) → skin
  kEndToEnd,   // skeleton → predicted joints → skin, joint + skin + vertex (LBS) losses
};

// How BatchNorm layers get their statistics while training.
enum class BatchNormMode {
  kBatch,   // per rank, over the rank's own shard (PyTorch DDP's default)
  kSync,    // over the whole global batch: statistics reduced across ranks
  kFrozen,  // running statistics (forward in Mode::kInfer: no batch statistics, no dropout)
};

std::string_view mode_name(TrainMode mode);               // skeleton | skin | end_to_end
std::string_view batchnorm_mode_name(BatchNormMode mode);  // batch | sync | frozen

struct DataConfig {
  // Directories (every importable file inside, sorted, not recursive), list files (".txt"
  // or ".list": one path a line, relative to the list; '#' comments) or single files.
  std::vector<std::string> paths;
  double validation_fraction = 0.2;  // of the identities, not of the files
  std::uint64_t split_seed = 1;
  int max_files = 0;  // 0 = all (after sorting; for quick runs)
  // Synthetic characters (core/synth): generated once at start, kept in memory.
  int synthetic_train = 0;
  int synthetic_validation = 0;
  double synthetic_ratio = 0.0;  // fraction of each epoch's samples that are synthetic
  std::uint64_t synthetic_seed = 1000;
  double synthetic_cells_per_height = 0.0;  // 0 = the generator's default (random 95–140)
  double synthetic_pose_probability = 0.0;
  std::int64_t synthetic_min_vertices = 5000, synthetic_max_vertices = 40000;
  // Point clouds (core/mesh/sampler.h): points = vertex_samples random vertices + the rest
  // on the surface.
  int points = 1024;
  int vertex_samples = 512;
  bool area_squared = true;  // the competition's face weighting (false: uniform area)
};

struct AugmentConfig {
  double repose_probability = 0.0;  // the competition's random pose, per joint up to angle
  double repose_angle_deg = 30.0;
  bool repose_root = false;         // false: the root stays upright
  double rotate_probability = 0.0;  // rotation about the vertical (y) axis
  double rotate_max_deg = 180.0;    // uniform in [−max, max]
  double scale_probability = 0.0;   // per-axis scale jitter before normalization
  double scale_min = 0.9, scale_max = 1.1;
  double mirror_probability = 0.0;  // x → −x with left/right joints (and skin rows) swapped
  // Body proportions through the rig (rig::part_scale_pose), before the re-pose: the head
  // scaled by U[0.9, head_scale_max] about the head joint, both arms by one U[limb_scale_min,
  // limb_scale_max] and both legs by another, so big heads and short limbs are seen.
  double proportion_probability = 0.0;
  double head_scale_max = 1.6;
  double limb_scale_min = 0.75, limb_scale_max = 1.1;
};

struct LossConfig {
  // Joint losses (skeleton and end-to-end).
  double joint_mse = 1.0;
  double chamfer = 0.0;
  double symmetry = 0.0;
  std::string symmetry_mode = "position";  // position | structure
  // Skin losses (skin and end-to-end).
  double skin_l1 = 1.0;
  double skin_symmetry = 0.0;
  double mirror_tolerance = 0.02;  // a point's mirror is the nearest point within this
  // Vertex loss through the differentiable LBS (end-to-end; also usable for skin).
  double vertex = 0.0;
  int vertex_poses = 2;
  double vertex_angle_deg = 30.0;
};

// End-to-end task weights, linear in the epoch from *_start to *_end over ramp_epochs
// (after that *_end): weight(e) = start + (end − start) · min(1, e / ramp_epochs).
struct EndToEndConfig {
  double joint_start = 1.0, joint_end = 0.5;
  double skin_start = 1.0, skin_end = 1.0;
  double vertex_start = 0.0, vertex_end = 1.0;
  int ramp_epochs = 10;
  // Until this epoch the skin network sees ground-truth joints (then the predicted ones).
  int gt_joints_epochs = 0;
};

struct OptimConfig {
  std::string variant = "adamw";  // adam | adamw
  double lr = 1e-3, lr_end = 1e-5;
  int warmup_epochs = 0;
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  double weight_decay = 1e-2;
  bool no_decay_bias_bn = true;  // biases and BatchNorm weights get no weight decay
  double clip_norm = 1.0;        // global L2 norm; 0 = off
};

struct ValidationConfig {
  int every_epochs = 1;
  int batch_size = 8;
  int max_vertices = 4096;  // vertices per character for skin_l1 / vertex_loss (0 = all)
  int vertex_loss_poses = 8;
  double vertex_loss_angle_deg = 30.0;
  std::uint64_t vertex_loss_seed = 2025;
  std::uint64_t sample_seed = 7;  // the (fixed) point clouds of the validation characters
  double repose_angle_deg = 0.0;  // > 0: validation characters re-posed by their own rig
  // > 1: each validation character sampled as this many clouds, for models that average
  // over them (core/predict/cloud_ensemble.h; rigctl evaluate --clouds).
  int clouds = 1;
  // The predicted skin pruned at the vertices (mesh::SkinTransferOptions; 0 = off).
  int skin_max_influences = 0;
  double skin_min_weight = 0.0;
  // The metric that picks the best checkpoint (lower is better); "" = by mode: j2j for
  // skeleton, skin_l1 for skin, vertex_loss for end_to_end.
  std::string best_metric;
  // Not read from JSON (rigctl evaluate's --centre-joints, --per-joint): the predicted joints
  // re-centred on the mesh (core/predict/section_centring.h), and "joint_error.<name>" keys
  // (‖pred − true‖ / 2, j2j's scale) per joint.
  predict::SectionCentringOptions section_centring;
  bool per_joint_errors = false;
};

struct TrainConfig {
  TrainMode mode = TrainMode::kSkeleton;
  models::ModelConfig model;       // skeleton or skin network (by mode)
  models::ModelConfig skin_model;  // end-to-end: the skin network
  std::string skeleton_checkpoint;  // skin mode: also evaluate on this model's joints
  // A warm start: the trained network (the skeleton network in skeleton and end-to-end
  // modes, the skin network in skin mode) starts from this checkpoint's tensors where
  // name and shape match; the rest keep their initialization, the optimizer starts fresh.
  std::string init_checkpoint;
  DataConfig data;
  AugmentConfig augment;
  LossConfig loss;
  EndToEndConfig end_to_end;
  OptimConfig optim;
  ValidationConfig validation;
  BatchNormMode batchnorm = BatchNormMode::kBatch;
  std::uint64_t seed = 1;  // data order, augmentation, dropout (parameters: model.seed)
  int epochs = 10;
  int batch_size = 16;            // global: split over the ranks
  int steps_per_epoch = 0;        // 0 = one pass over the epoch's samples
  bool drop_last = true;          // drop an incomplete last batch
  int checkpoint_every_steps = 0; // 0 = only at the end of every epoch
  int log_every_steps = 1;
  bool tensorboard = true;        // DIR/events.out.tfevents.* (rank 0)
};

}  // namespace autorig::train
