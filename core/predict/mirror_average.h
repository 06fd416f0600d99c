// Test-time symmetry: a model run on the cloud and on its mirror image (x → −x) in one
// batch of 2B, the mirror's output carried back (x negated, left and right joints swapped,
// rig::kMirrorJoint) and the two averaged.  Inference only: backward throws.
//
//   MirrorAveragedSkeleton:  points 3 × (B·N)                 → joints 3 × (B·J)
//   MirrorAveragedSkin:      points 3 × (B·N), joints 3 × (B·J) → skin J × (B·N)
//
// Both wrap a model they do not own (its parameters and thread pool stay the inner's).
#pragma once

#include "core/models/model.h"

namespace autorig::predict {

template <class T>
class MirrorAveragedSkeleton final : public models::SkeletonModel<T> {
 public:
  explicit MirrorAveragedSkeleton(models::SkeletonModel<T>& inner)
      : models::SkeletonModel<T>(inner.config()), inner_(&inner) {}
  const nn::Mat<T>& forward(const nn::Mat<T>& points, nn::Index batch, nn::Mode mode) override;
  void backward(const nn::Mat<T>& djoints) override;

 private:
  models::SkeletonModel<T>* inner_;
  nn::Mat<T> both_;    // 3 × (2B·N): the cloud, then its mirror image
  nn::Mat<T> joints_;  // 3 × (B·J)
};

template <class T>
class MirrorAveragedSkin final : public models::SkinModel<T> {
 public:
  explicit MirrorAveragedSkin(models::SkinModel<T>& inner)
      : models::SkinModel<T>(inner.config()), inner_(&inner) {}
  const nn::Mat<T>& forward(const nn::Mat<T>& points, const nn::Mat<T>& joints, nn::Index batch,
                            nn::Mode mode) override;
  const nn::Mat<T>& backward(const nn::Mat<T>& dskin) override;

 private:
  models::SkinModel<T>* inner_;
  nn::Mat<T> both_points_;  // 3 × (2B·N)
  nn::Mat<T> both_joints_;  // 3 × (2B·J)
  nn::Mat<T> skin_;         // J × (B·N)
};

}  // namespace autorig::predict
