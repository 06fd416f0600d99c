#pragma once

#include "core/models/blocks.h"
#include "core/models/model.h"
#include "core/models/pct_encoder.h"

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
// skin = softmax over joints of Jfᵀ V / √feat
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
  MlpEncoder<T> vertex_mlp_, joint_mlp_;
  SimilaritySoftmax<T> similarity_;
  Index n_ = 0, j_ = 0;
  Mat<T> latent_;                  // feat × B
  Mat<T> vertex_in_, joint_in_;    // (3+feat) × (B·N), (3+feat) × (B·J)
  Mat<T> dlatent_, scratch_, djoints_;
};

}  // namespace autorig::models
