#pragma once

#include "core/models/model.h"
#include "core/models/ptcnn_backbone.h"
#include "core/nn/joint_vote.h"

#include <optional>

namespace autorig::models {

// ptcnn-vote-skeleton: the PTCNN backbone, then a per-point head whose outputs vote for
// every joint (core/nn/joint_vote.h):
//   F: fuse × (B·S2) → vote_head.0 Conv(fuse→head_hidden) .1 BN ReLU → H: head_hidden × (B·S2)
//   H → vote_head.3 Conv(→4J) → votes 4J × (B·S2)
//   joint j = Σ_s softmax_s(L_js) · (xyz₂_s + O_js)                          → ĵ: 3 × (B·J)
// The joints are found among the sampled points, not regressed from one global code.
//
// ptcnn-refine-skeleton (refine): coarse to fine.  A second vote from the same H,
//   H → refine_head.3 Conv(→4J) → votes₂;  bias_js = −|xyz₂_s − ĵ_j|² / (2σ²), σ = kRefineSigma
//   joint j = Σ_s softmax_s(L₂_js + bias_js) · (xyz₂_s + O₂_js)               → 3 × (B·J)
// so each joint is re-estimated from the points near its first estimate.  Every tensor of
// ptcnn-vote-skeleton keeps its name (a trained one is a warm start); the gradient reaches
// ĵ through the bias.
template <class T>
class PtcnnVoteSkeleton final : public SkeletonModel<T> {
 public:
  static constexpr T kRefineSigma = T(0.1);  // in the normalized cube: about a limb's width
  static constexpr T kRefineKappa = T(1) / (T(2) * kRefineSigma * kRefineSigma);  // 1/(2σ²)

  explicit PtcnnVoteSkeleton(const ModelConfig& c, bool refine = false);
  const Mat<T>& forward(const Mat<T>& points, Index batch, Mode mode) override;
  void backward(const Mat<T>& djoints) override;

 private:
  PtcnnBackbone<T> backbone_;
  nn::ConvBnAct<T> hidden_;
  nn::Dense<T> votes_;
  nn::JointVote<T> vote_;
  std::optional<nn::Dense<T>> refine_votes_;
  nn::JointVote<T> refine_vote_;
  Mat<T> locality_;  // J × (B·S2): the bias of the second vote
  Mat<T> dcoarse_;   // 3 × (B·J)
  Mat<T> dhidden_;   // head_hidden × (B·S2)
};

}  // namespace autorig::models
