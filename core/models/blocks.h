// Building blocks shared by the model files (docs/models.md names their parameters).
#pragma once

#include "core/models/model_config.h"
#include "core/nn/conv_bn_act.h"
#include "core/nn/tensor.h"

#include <string>

namespace autorig::models {

using nn::Index;
using nn::Mat;
using nn::Mode;

// The organizers' global head after max pooling:
//   linear1 (no bias) bn6 ReLU dp1 → linear2 bn7 ReLU dp2 → linear3
//   x: fuse × B → feat × B
template <class T>
class GlobalHead {
 public:
  GlobalHead(nn::ParamStore<T>& store, const std::string& prefix, const ModelConfig& c, nn::Rng* rng);
  const Mat<T>& forward(const Mat<T>& x, Mode mode);
  const Mat<T>& backward(const Mat<T>& dy);  // → d x: fuse × B

 private:
  nn::ConvBnAct<T> linear1_;
  nn::Dropout<T> dp1_;
  nn::ConvBnAct<T> linear2_;
  nn::Dropout<T> dp2_;
  nn::Dense<T> linear3_;
};

// The skeleton head  mlp.0 Linear(feat→mlp_hidden) mlp.1 BN ReLU mlp.3 Linear(→3J):
//   feat × B → joints 3 × (B·J)
template <class T>
class JointRegressionHead {
 public:
  JointRegressionHead(nn::ParamStore<T>& store, const ModelConfig& c);
  const Mat<T>& forward(const Mat<T>& x, Mode mode);
  const Mat<T>& backward(const Mat<T>& djoints);  // djoints 3 × (B·J) → feat × B

 private:
  Index joints_;
  nn::ConvBnAct<T> hidden_;
  nn::Dense<T> out_;
  Mat<T> y_, dflat_;
};

// prefix.encoder.{0,1,3,4}: Linear BN ReLU Linear BN ReLU;  in × M → out × M
template <class T>
class MlpEncoder {
 public:
  MlpEncoder(nn::ParamStore<T>& store, const std::string& prefix, Index in, Index hidden, Index out);
  const Mat<T>& forward(const Mat<T>& x, Mode mode) { return l2_.forward(l1_.forward(x, mode), mode); }
  const Mat<T>& backward(const Mat<T>& dy) { return l1_.backward(l2_.backward(dy)); }

 private:
  nn::ConvBnAct<T> l1_, l2_;
};

// skin(:, b·N + n) = softmax over joints of  Jf_bᵀ · V(:, b·N + n) / √d [+ bias(:, b·N + n)]
//   V: d × (B·N), Jf: d × (B·J), bias (optional): J × (B·N) → skin: J × (B·N)
template <class T>
class SimilaritySoftmax {
 public:
  const Mat<T>& forward(const Mat<T>& v, const Mat<T>& jf, Index batch, nn::ThreadPool* pool,
                        const Mat<T>* bias = nullptr);
  // dskin: J × (B·N); afterwards dv(): d × (B·N), djf(): d × (B·J), dlogits(): J × (B·N)
  // (the gradient of the bias).
  void backward(const Mat<T>& dskin);
  const Mat<T>& dv() const { return dv_; }
  const Mat<T>& djf() const { return djf_; }
  const Mat<T>& dlogits() const { return dlogits_; }

 private:
  const Mat<T>* v_ = nullptr;
  const Mat<T>* jf_ = nullptr;
  nn::ThreadPool* pool_ = nullptr;
  Index batch_ = 0;
  Mat<T> skin_, dlogits_, dv_, djf_;
};

// out = [top; broadcast of per-sample columns]: top r × (B·n), per_sample c × B → (r+c) × (B·n)
template <class T>
void concat_broadcast(const Mat<T>& top, const Mat<T>& per_sample, Index n, Mat<T>& out);
// Sum over each sample's n columns of rows [row, end): the backward of the broadcast.
template <class T>
void sum_broadcast_grad(const Mat<T>& d, Index row, Index n, Mat<T>& out);

}  // namespace autorig::models
