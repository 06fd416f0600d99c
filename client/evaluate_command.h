// `rigctl evaluate`: the validation identities of a training config scored with the
// trainer's own validation (core/train/validation.h: j2j, skin_l1, vertex_loss), at rest or
// re-posed, for trained checkpoints or for the template floor.
//
//   rigctl evaluate --config TRAIN.json --skeleton SKEL.ckpt [--skin SKIN.ckpt]
//                   [--repose DEG] [--mirror-average] [--clouds K] [--centre-joints J,…] [--per-joint]
//                   [--threads N] [--json]
//   rigctl evaluate --config TRAIN.json --template [--repose DEG] [--json]
//   rigctl evaluate --character FILE [--character FILE …] --skeleton CKPT --skin CKPT
//                   [--repose DEG] [--json]                  (client/evaluate_files.h)
//
// --template: the mean training skeleton (normalized) for every character, and each point
// bound wholly to the joint of its nearest bone segment — what a network must beat.
// --repose DEG: every validation character deformed by its own rig under a fixed-seed random
// pose of up to DEG per joint, root upright (validation.repose_angle_deg).
// --clouds K: each character sampled as K clouds, the joints averaged over them
// (predict::RiggerOptions::clouds).
// --centre-joints l_hand,r_hand,…: those joints moved to the middle of the mesh's section
// across their bone (core/predict/section_centring.h).  --per-joint: each joint's error too.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace autorig::client {

struct EvaluateOptions {
  std::string config_path, skeleton_path, skin_path;
  bool use_template = false;
  double repose_deg = 0;
  int threads = 1;
  bool mirror_average = false;  // test-time symmetry (core/predict/mirror_average.h)
  int max_influences = 0;       // skin pruning at the vertices (mesh::SkinTransferOptions)
  double min_weight = 0;
  int clouds = 1;               // test-time resampling (core/predict/cloud_ensemble.h)
  std::vector<int> centre_joints;  // re-centred on the mesh (core/predict/section_centring.h)
  bool per_joint = false;          // "joint_error.<name>" metrics
};

// {"config", "validation_characters": [names], "models", "repose_deg", "mirror_average",
//  "clouds", "max_influences", "min_weight", "characters", "metrics": {name: value}}.  Throws
// std::invalid_argument / std::runtime_error with the reason.
nlohmann::json evaluate(const EvaluateOptions& options);

int run_evaluate(const std::vector<std::string>& args);

}  // namespace autorig::client
