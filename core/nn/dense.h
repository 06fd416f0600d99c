// Kernel-1 Conv1d and Linear: the same GEMM in our layout (tensor.h).
//   x: in × M   →   y = W·x + b: out × M        W: out × in, b: out × 1
#pragma once

#include "core/nn/param_store.h"
#include "core/nn/tensor.h"

#include <string>

namespace autorig::nn {

template <class T>
class Dense {
 public:
  Dense(ParamStore<T>& store, const std::string& name, Index in, Index out, bool bias);

  // Keeps a pointer to x for backward: x must stay alive and unchanged until then.
  // Returns the layer's own output buffer (callers may apply an activation in place).
  Mat<T>& forward(const Mat<T>& x);
  // y = W·x + b + residual (out × M), the residual added in the GEMM's finish.  Its
  // gradient is dy itself: backward is unchanged.
  Mat<T>& forward(const Mat<T>& x, const Eigen::Ref<const Mat<T>>& residual);
  // dy: out × M.  Accumulates dW += dy·xᵀ, db += Σ_cols dy; returns dx = Wᵀ·dy (in × M),
  // or an empty matrix when want_dx is false (the input is data, not a variable).
  const Mat<T>& backward(const Mat<T>& dy, bool want_dx = true);

  Index in() const { return in_; }
  Index out() const { return out_; }
  const Mat<T>& output() const { return y_; }
  MatMap<T> weight() { return store_->value(w_); }
  MatMap<T> weight_grad() { return store_->grad(w_); }
  bool has_bias() const { return has_bias_; }
  MatMap<T> bias() { return store_->value(b_); }
  MatMap<T> bias_grad() { return store_->grad(b_); }
  ThreadPool* pool() const { return store_->pool(); }

 private:
  ParamStore<T>* store_;
  Index in_, out_;
  TensorId w_;
  TensorId b_ = 0;
  bool has_bias_;
  const Mat<T>* x_ = nullptr;
  Mat<T> y_, dx_;
};

}  // namespace autorig::nn
