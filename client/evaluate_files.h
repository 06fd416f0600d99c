// `rigctl evaluate --character FILE …`: single rigged files (not a training split) rigged by
// the served path (core/predict/rigger.h: normalize, sample, both networks, skin transfer to
// every vertex) and scored against their own rigs with the competition's metrics.
//
// Files whose rig lacks some of the 22 joints (the KayKit mannequin: no neck, upper chest or
// shoulders) are scored on the joints they have: j2j between the found joints only, and the
// predicted skin of a missing joint folded into its nearest found ancestor — the rule the
// importer applies to the file's own weights (docs/import.md) — before skin_l1 and
// vertex_loss.  The missing joints are listed in the result.
#pragma once

#include "core/rig/posing.h"

#include <nlohmann/json.hpp>

#include <optional>

#include <string>
#include <vector>

namespace autorig::client {

struct EvaluateFilesOptions {
  std::vector<std::string> files;
  std::string skeleton_path, skin_path;  // checkpoints; both required
  double repose_deg = 0;                 // > 0: each file re-posed by its own rig first (root upright)
  std::uint64_t pose_seed = 2025;        // the re-pose draw
  int threads = 1;
  bool mirror_average = false;           // test-time symmetry (RiggerOptions)
  int clouds = 1;                        // test-time resampling (RiggerOptions)
  int max_influences = 0;                // skin pruning (mesh::SkinTransferOptions)
  double min_weight = 0;
  std::vector<int> centre_joints;        // RiggerOptions::section_centring
  // The template floor instead of checkpoints: this mean skeleton (normalized cube) and
  // nearest-bone skin (client/template_rig.h).
  std::optional<rig::JointMatrix> template_joints;
};

// {"models", "repose_deg", "characters": [{file, vertices, missing_joints, j2j, skin_l1,
// vertex_loss}], "mean": {j2j, skin_l1, vertex_loss}}.  Throws std::invalid_argument for a
// file that does not import or is unrigged, std::runtime_error for a checkpoint that does not load.
nlohmann::json evaluate_files(const EvaluateFilesOptions& options);

}  // namespace autorig::client
