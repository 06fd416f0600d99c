// SimpleSkinModel's vertex and joint MLPs, MlpEncoder on [p; latent of p's sample], without
// forming the concatenation.  The first layer's weight splits as W = [W_p | W_g], so
//   W·[p; g_b] + b = W_p·p + (W_g·g_b + b)
// and the per-sample part is one column per sample instead of one per point: at 1024
// points and a 256-wide latent that is 99 % of the layer's FLOPs (docs/models.md).
// The parameters are MlpEncoder's, by the same names: prefix.encoder.{0,1,3,4}.
//   p: P × (B·n) per point, g: F × B per sample  →  out × (B·n)
#pragma once

#include "core/nn/batchnorm.h"
#include "core/nn/conv_bn_act.h"
#include "core/nn/param_store.h"

#include <string>

namespace autorig::models {

using nn::Index;
using nn::Mat;
using nn::Mode;
using nn::Vec;

template <class T>
class PointLatentMlp {
 public:
  PointLatentMlp(nn::ParamStore<T>& store, const std::string& prefix, Index point_dims,
                 Index latent_dims, Index hidden, Index out);

  // p and g must stay alive and unchanged until backward.
  const Mat<T>& forward(const Mat<T>& p, const Mat<T>& g, Mode mode);
  // dy: out × (B·n).  Accumulates the parameter gradients and computes dg (F × B) and, when
  // want_dp, dp (P × (B·n)).
  void backward(const Mat<T>& dy, bool want_dp);
  const Mat<T>& dp() const { return dp_; }
  const Mat<T>& dg() const { return dg_; }

 private:
  void first_layer(Mode mode);  // z_ and h_ of the reference path (BN unfolded)

  nn::ParamStore<T>* store_;
  Index point_dims_, latent_dims_, hidden_;
  nn::TensorId w_, b_;  // hidden × (P + F), hidden × 1
  nn::BatchNorm<T> bn_;
  nn::ConvBnAct<T> l2_;
  const Mat<T>* p_ = nullptr;
  const Mat<T>* g_ = nullptr;
  Index n_ = 0;
  bool folded_ = false;     // inference: BN folded, z_ holds ReLU(BN(·)) directly
  Mat<T> per_sample_;       // hidden × B: W_g·g + b (folded: scale ⊙ (…) + shift)
  Mat<T> z_;                // hidden × (B·n): first layer before BN (folded: after ReLU)
  Mat<T>* h_ = nullptr;     // ReLU(BN(z_)), BN's own buffer
  Mat<T> folded_wp_;        // hidden × P: diag(scale)·W_p
  Vec<T> scale_, shift_;
  Mat<T> dpre_, dsum_, dp_, dg_;  // dsum_: hidden × B, Σ over each sample's columns of dz
};

}  // namespace autorig::models
