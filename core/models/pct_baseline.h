#pragma once

#include "core/models/blocks.h"
#include "core/models/model.h"
#include "core/models/pct_encoder.h"
#include "core/models/point_latent_mlp.h"

namespace autorig::models {

// points 3 × (B·N) → PctEncoder (feat × B) → JointRegressionHead → joints 3 × (B·J)
template <class T>
class PctBaselineSkeleton final : public SkeletonModel<T> {
 public:
  explicit PctBaselineSkeleton(const ModelConfig& c);
  const Mat<T>& forward(const Mat<T>& points, Index batch, Mode mode) override;
  void backward(const Mat<T>& djoints) override;
  nn::Rng* dropout_rng() override { return &rng_; }

 private:
  nn::Rng rng_;  // dropout masks
  PctEncoder<T> encoder_;
  JointRegressionHead<T> head_;
};

// latent = ReLU(PctEncoder(points)); V = vertex_mlp([xyz; latent]); Jf = joint_mlp([joint; latent]);
// skin = softmax over joints of Jfᵀ V / √feat.  The MLPs never form [·; latent]
// (point_latent_mlp.h).
template <class T>
class PctBaselineSkin final : public SkinModel<T> {
 public:
  explicit PctBaselineSkin(const ModelConfig& c);
  const Mat<T>& forward(const Mat<T>& points, const Mat<T>& joints, Index batch, Mode mode) override;
  const Mat<T>& backward(const Mat<T>& dskin) override;
  nn::Rng* dropout_rng() override { return &rng_; }

 private:
  nn::Rng rng_;
  PctEncoder<T> encoder_;
  PointLatentMlp<T> vertex_mlp_, joint_mlp_;
  SimilaritySoftmax<T> similarity_;
  Mat<T> latent_;  // feat × B
  Mat<T> dlatent_;
};

}  // namespace autorig::models
