#pragma once

#include "core/models/blocks.h"
#include "core/models/bone_distance.h"
#include "core/models/model.h"
#include "core/models/ptcnn_backbone.h"
#include "core/nn/grouping.h"
#include "core/nn/multihead_attention.h"
#include "core/nn/pooling.h"

#include <optional>

namespace autorig::models {

// ptcnn-skeleton: 22 learned queries attend over the backbone's F (per sample), then
// mlp_head: Linear(fuse→head_hidden) ReLU Linear(→3) per joint → joints 3 × (B·J).
template <class T>
class PtcnnSkeleton final : public SkeletonModel<T> {
 public:
  explicit PtcnnSkeleton(const ModelConfig& c);
  const Mat<T>& forward(const Mat<T>& points, Index batch, Mode mode) override;
  void backward(const Mat<T>& djoints) override;
  nn::Rng* dropout_rng() override { return &rng_; }

 private:
  nn::Rng rng_;
  PtcnnBackbone<T> backbone_;
  nn::TensorId queries_id_;  // joint_queries: fuse × J
  nn::MultiheadAttention<T> attention_;
  nn::ConvBnAct<T> head0_;
  nn::Dense<T> head2_;
  Mat<T> queries_;  // fuse × (B·J): the learned queries repeated per sample
};

// ptcnn-noattn-skeleton: backbone → max over points → GlobalHead → JointRegressionHead.
template <class T>
class PtcnnNoAttnSkeleton final : public SkeletonModel<T> {
 public:
  explicit PtcnnNoAttnSkeleton(const ModelConfig& c);
  const Mat<T>& forward(const Mat<T>& points, Index batch, Mode mode) override;
  void backward(const Mat<T>& djoints) override;
  nn::Rng* dropout_rng() override { return &rng_; }

 private:
  nn::Rng rng_;
  PtcnnBackbone<T> backbone_;
  nn::MaxPoolGroups<T> pool_;
  GlobalHead<T> global_;
  JointRegressionHead<T> head_;
};

// ptcnn-skin: per-point [xyz; f0; F interpolated from the 3 nearest sampled points] →
// vertex_mlp → V; per-joint [joint; max-pooled F] → joint_mlp → Jf; softmax(Jfᵀ V / √d).
// ptcnn-bone-skin (bone_prior): the same network and parameter names plus one scalar θ,
// softmax(Jfᵀ V / √d − kBonePriorUnit·θ · D) with D the squared point-to-bone distances
// (bone_distance.h).  θ starts at 0, so a trained ptcnn-skin is its exact starting point.
template <class T>
class PtcnnSkin final : public SkinModel<T> {
 public:
  // θ is stored in units of kBonePriorUnit: Adam moves a parameter by about lr per step, and
  // the weight the distances need is in the hundreds (D ~ 1e-3..1e-2 in the unit cube).
  static constexpr T kBonePriorUnit = T(1e4);

  explicit PtcnnSkin(const ModelConfig& c, bool bone_prior = false);
  const Mat<T>& forward(const Mat<T>& points, const Mat<T>& joints, Index batch, Mode mode) override;
  const Mat<T>& backward(const Mat<T>& dskin) override;
  nn::Rng* dropout_rng() override { return &rng_; }

 private:
  void interpolate(const Mat<T>& points, const Mat<T>& fused, Index batch);

  nn::Rng rng_;
  PtcnnBackbone<T> backbone_;
  nn::MaxPoolGroups<T> pool_;
  MlpEncoder<T> vertex_mlp_, joint_mlp_;
  SimilaritySoftmax<T> similarity_;
  std::optional<nn::TensorId> bone_scale_id_;  // bone_prior.scale: 1 × 1
  BoneDistance<T> bone_distance_;
  Mat<T> bone_bias_;  // J × (B·N): −unit·θ·D
  Index n_ = 0, j_ = 0, s_ = 0;
  nn::IndexVec nearest_;
  nn::SearchScratch<T> search_;
  nn::IndexVec interp_idx_;  // (B·N)·k: column in F of each neighbour
  Mat<T> interp_w_;          // k × (B·N): normalized inverse squared distances
  Mat<T> interp_;            // fuse × (B·N)
  Mat<T> vertex_in_;         // (3 + stem + fuse) × (B·N)
  Mat<T> joint_in_;          // (3 + fuse) × (B·J)
  Mat<T> dfused_, dglobal_, df0_, djoints_;
};

}  // namespace autorig::models
