// act(BN(W·x [+ b])) and then the max over groups of consecutive columns: conv_fuse and
// the max over points of the PCT encoder.
//   x: in × (G·n) → y: out × G,   y(c, g) = max_k act(BN(W·x))(c, g·n + k)
// Inference takes the maxima in the GEMM's finish, so the out × (G·n) activation is never
// stored (64 MiB for pct-baseline at batch 16); a backward after it recomputes the
// activation and the argmax routing.
#pragma once

#include "core/nn/conv_bn_act.h"
#include "core/nn/pooling.h"

#include <string>

namespace autorig::nn {

template <class T>
class ConvBnActMax {
 public:
  ConvBnActMax(ParamStore<T>& store, const std::string& conv_name, const std::string& bn_name,
               Index in, Index out, bool bias, Activation act)
      : conv_(store, conv_name, bn_name, in, out, bias, act) {}

  const Mat<T>& forward(const Mat<T>& x, Index group_size, Mode mode) {
    x_ = &x;
    group_size_ = group_size;
    fused_ = mode == Mode::kInfer;
    if (fused_) return conv_.forward_group_max(x, group_size);
    return pool_.forward(conv_.forward(x, mode), group_size, mode, conv_.pool());
  }

  // dy: out × G → dx: in × (G·n) (empty when want_dx is false).
  const Mat<T>& backward(const Mat<T>& dy, bool want_dx = true) {
    if (fused_) {  // the activation and its argmax were never stored
      pool_.forward(conv_.forward(*x_, Mode::kInfer), group_size_, Mode::kInfer, conv_.pool());
      fused_ = false;
    }
    return conv_.backward(pool_.backward(dy), want_dx);
  }

 private:
  ConvBnAct<T> conv_;
  MaxPoolGroups<T> pool_;
  const Mat<T>* x_ = nullptr;
  Index group_size_ = 0;
  bool fused_ = false;
};

}  // namespace autorig::nn
