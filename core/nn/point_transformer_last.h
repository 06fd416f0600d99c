// Point_Transformer_Last(C) (docs/models.md):
//   h0  = ReLU(bn1(conv1(x))) + conv_pos(xyz)          C × (B·S)
//   xᵢ  = saᵢ(xᵢ₋₁, xyz), i = 1..4;   out = [x1; x2; x3; x4]   4C × (B·S)
#pragma once

#include "core/nn/conv_bn_act.h"
#include "core/nn/offset_attention.h"

#include <array>
#include <memory>
#include <string>

namespace autorig::nn {

template <class T>
class PointTransformerLast {
 public:
  PointTransformerLast(ParamStore<T>& store, const std::string& name, Index channels);

  const Mat<T>& forward(const Mat<T>& x, const Mat<T>& xyz, Index batch, Mode mode);
  // dy: 4C × (B·S) → dx: C × (B·S).
  const Mat<T>& backward(const Mat<T>& dy);

 private:
  ConvBnAct<T> conv1_;
  Dense<T> conv_pos_;
  std::array<std::unique_ptr<OffsetAttention<T>>, 4> sa_;
  Mat<T> h0_, y_, dx_;
};

}  // namespace autorig::nn
