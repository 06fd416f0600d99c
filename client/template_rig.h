// The template floor of `rigctl evaluate --template`: the mean training skeleton for every
// input, and each point bound to the joint whose bone is nearest.  Inference only.
//
//   TemplateSkeleton:  points 3 × (B·N)                  → the mean joints 3 × (B·22) per sample
//   NearestBoneSkin:   points 3 × (B·N), joints 3 × (B·22) → one-hot skin 22 × (B·N)
#pragma once

#include "core/models/model.h"
#include "core/rig/posing.h"

namespace autorig::client {

class TemplateSkeleton final : public models::SkeletonModel<float> {
 public:
  explicit TemplateSkeleton(const rig::JointMatrix& mean);  // in the normalized cube
  const nn::Mat<float>& forward(const nn::Mat<float>& points, nn::Index batch, nn::Mode mode) override;
  void backward(const nn::Mat<float>& djoints) override;

 private:
  rig::JointMatrix mean_;
  nn::Mat<float> out_;
};

// Each point's bone: the segments from a joint to each child (the joint itself for a leaf).
class NearestBoneSkin final : public models::SkinModel<float> {
 public:
  NearestBoneSkin();
  const nn::Mat<float>& forward(const nn::Mat<float>& points, const nn::Mat<float>& joints, nn::Index batch,
                                nn::Mode mode) override;
  const nn::Mat<float>& backward(const nn::Mat<float>& dskin) override;

 private:
  nn::Mat<float> out_;
};

}  // namespace autorig::client
