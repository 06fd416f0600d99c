// Test-time resampling: each mesh sampled as K independent clouds of N points, the skeleton
// network run on all K in one batch of K·B and its joints averaged.  The network's error on
// a body it knows is mostly the noise of which 1024 points it was shown (docs/experiments.md:
// at rest, 4 clouds take the per-joint error from 0.020 to 0.014), and an average over
// independent clouds removes that noise.  The skin network runs on every cloud against the
// averaged joints, so the transfer to the vertices sees K·N points.  Inference only:
// backward throws.
//
// A mesh's K clouds are contiguous: points 3 × (B·K·N), cloud k of mesh b at columns
// (b·K + k)·N.  The models' `batch` is B (meshes), as for the inner model with K = 1.
//
//   CloudEnsembleSkeleton:  points 3 × (B·K·N)                 → joints 3 × (B·J)
//   CloudEnsembleSkin:      points 3 × (B·K·N), joints 3 × (B·J) → skin J × (B·K·N)
//
// Both wrap a model they do not own (its parameters and thread pool stay the inner's).
#pragma once

#include "core/models/model.h"

namespace autorig::predict {

template <class T>
class CloudEnsembleSkeleton final : public models::SkeletonModel<T> {
 public:
  CloudEnsembleSkeleton(models::SkeletonModel<T>& inner, int clouds);
  const nn::Mat<T>& forward(const nn::Mat<T>& points, nn::Index batch, nn::Mode mode) override;
  void backward(const nn::Mat<T>& djoints) override;

 private:
  models::SkeletonModel<T>* inner_;
  int clouds_;
  nn::Mat<T> joints_;  // 3 × (B·J)
};

template <class T>
class CloudEnsembleSkin final : public models::SkinModel<T> {
 public:
  CloudEnsembleSkin(models::SkinModel<T>& inner, int clouds);
  const nn::Mat<T>& forward(const nn::Mat<T>& points, const nn::Mat<T>& joints, nn::Index batch,
                            nn::Mode mode) override;
  const nn::Mat<T>& backward(const nn::Mat<T>& dskin) override;

 private:
  models::SkinModel<T>* inner_;
  int clouds_;
  nn::Mat<T> joints_;  // 3 × (B·K·J): each mesh's joints once per cloud
};

}  // namespace autorig::predict
