#include "core/nn/point_transformer_last.h"


namespace autorig::nn {

template <class T>
PointTransformerLast<T>::PointTransformerLast(ParamStore<T>& store, const std::string& name,
                                              Index channels)
    : channels_(channels),
      conv1_(store, name + ".conv1", name + ".bn1", channels, channels, false, Activation::kReLU),
      conv_pos_(store, name + ".conv_pos", 3, channels, false) {
  for (std::size_t i = 0; i < sa_.size(); ++i)
    sa_[i] = std::make_unique<OffsetAttention<T>>(store, name + ".sa" + std::to_string(i + 1),
                                                  channels);
}

template <class T>
const Mat<T>& PointTransformerLast<T>::forward(const Mat<T>& x, const Mat<T>& xyz, Index batch,
                                               Mode mode) {
  h0_ = conv1_.forward(x, mode) + conv_pos_.forward(xyz);
  // Each SA layer writes its output into its rows of y_, where the next layer reads it.
  const Index c = channels_;
  y_.resize(4 * c, x.cols());
  sa_[0]->forward_into(h0_, xyz, batch, mode, y_.topRows(c));
  for (Index i = 1; i < 4; ++i)
    sa_[static_cast<std::size_t>(i)]->forward_into(y_.middleRows((i - 1) * c, c), xyz, batch, mode,
                                                   y_.middleRows(i * c, c));
  return y_;
}

template <class T>
const Mat<T>& PointTransformerLast<T>::backward(const Mat<T>& dy) {
  const Index c = channels_;
  // x_{i} feeds both the concat and sa_{i+1}: its gradient is the sum of the two.
  dx_ = dy.middleRows(3 * c, c);
  for (int i = 3; i >= 1; --i) {
    dx_ = sa_[static_cast<std::size_t>(i)]->backward(dx_) + dy.middleRows((i - 1) * c, c);
  }
  dx_ = sa_[0]->backward(dx_);
  conv_pos_.backward(dx_, /*want_dx=*/false);
  return conv1_.backward(dx_);
}

template class PointTransformerLast<float>;
template class PointTransformerLast<double>;

}  // namespace autorig::nn
