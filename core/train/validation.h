// Validation of the networks being trained on fixed samples of the validation characters,
// with the competition's metrics (core/rig/metrics.h): j2j on the joints, skin_l1 and
// vertex_loss on a subset of each mesh's vertices (skin carried from the sampled points by
// 3-NN inverse distance, core/mesh/skin_transfer.h).  Sharded over ranks (sample i on rank
// i mod size), the sums reduced, so every rank gets the same numbers.
//
// Keys by mode (means over characters; "real." / "synthetic." copies when both kinds exist):
//   skeleton    j2j, vertex_loss (predicted joints with the true skin)
//   skin        skin_l1, vertex_loss (true joints, predicted skin); with an evaluation
//               skeleton also j2j, skin_l1_pred_joints, vertex_loss_pred_joints (the skin
//               network on predicted joints, the way it is used)
//   end_to_end  j2j, skin_l1, vertex_loss (everything predicted)
// With config.per_joint_errors also joint_error.<name> wherever j2j is.  With
// config.section_centring the predicted joints are re-centred on each sample's mesh
// (core/predict/section_centring.h) before anything is scored or the skin runs on them.
#pragma once

#include "core/models/model.h"
#include "core/train/communicator.h"
#include "core/train/sample.h"
#include "core/train/train_config.h"

#include <map>
#include <string>
#include <vector>

namespace autorig::train {

struct ValidationModels {
  models::SkeletonModel<float>* skeleton = nullptr;       // trained (skeleton, end_to_end)
  models::SkinModel<float>* skin = nullptr;               // trained (skin, end_to_end)
  models::SkeletonModel<float>* eval_skeleton = nullptr;  // skin mode: a fixed skeleton network
};

// The fixed validation samples: sampled once (validation.sample_seed), with vertex subsets.
std::vector<Sample> make_validation_samples(const std::vector<Character>& characters,
                                            const TrainConfig& config);

std::map<std::string, double> validate(const std::vector<Sample>& samples, const ValidationModels& m,
                                       TrainMode mode, const ValidationConfig& config, Communicator& comm);

}  // namespace autorig::train
