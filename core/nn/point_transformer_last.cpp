#include "core/nn/point_transformer_last.h"


namespace autorig::nn {

template <class T>
PointTransformerLast<T>::PointTransformerLast(ParamStore<T>& store, const std::string& name,
                                              Index channels)
    : conv1_(store, name + ".conv1", name + ".bn1", channels, channels, false, Activation::kReLU),
      conv_pos_(store, name + ".conv_pos", 3, channels, false) {
  for (std::size_t i = 0; i < sa_.size(); ++i)
    sa_[i] = std::make_unique<OffsetAttention<T>>(store, name + ".sa" + std::to_string(i + 1),
                                                  channels);
}

template <class T>
const Mat<T>& PointTransformerLast<T>::forward(const Mat<T>& x, const Mat<T>& xyz, Index batch,
                                               Mode mode) {
  h0_ = conv1_.forward(x, mode) + conv_pos_.forward(xyz);
  forward_chain(sa_, h0_, xyz, batch, mode, y_);
  return y_;
}

template <class T>
const Mat<T>& PointTransformerLast<T>::backward(const Mat<T>& dy) {
  const Mat<T>& dh0 = backward_chain(sa_, dy, dx_);
  conv_pos_.backward(dh0, /*want_dx=*/false);
  return conv1_.backward(dh0);
}

template class PointTransformerLast<float>;
template class PointTransformerLast<double>;

}  // namespace autorig::nn
