#include "core/models/pct_encoder.h"

namespace autorig::models {

using nn::Activation;

template <class T>
PctEncoder<T>::PctEncoder(nn::ParamStore<T>& store, const std::string& prefix,
                          const ModelConfig& c, nn::Rng* rng)
    : conv1_(store, prefix + ".conv1", prefix + ".bn1", 3, c.embed, false, Activation::kReLU),
      conv2_(store, prefix + ".conv2", prefix + ".bn2", c.embed, c.embed, false, Activation::kReLU),
      fuse_max_(store, prefix + ".conv_fuse.0", prefix + ".conv_fuse.1", 4 * c.embed, c.fuse, false,
                Activation::kLeakyReLU),
      head_(store, prefix, c, rng) {
  for (std::size_t i = 0; i < sa_.size(); ++i)
    sa_[i] = std::make_unique<nn::OffsetAttention<T>>(store, prefix + ".sa" + std::to_string(i + 1),
                                                      c.embed);
}

template <class T>
const Mat<T>& PctEncoder<T>::forward(const Mat<T>& points, Index batch, Mode mode) {
  n_ = points.cols() / batch;
  const Mat<T>& x0 = conv2_.forward(conv1_.forward(points, mode), mode);
  nn::forward_chain(sa_, x0, points, batch, mode, cat_);
  return head_.forward(fuse_max_.forward(cat_, n_, mode), mode);  // fuse × B → feat × B
}

template <class T>
void PctEncoder<T>::backward(const Mat<T>& dfeat) {
  const Mat<T>& dcat = fuse_max_.backward(head_.backward(dfeat));
  conv1_.backward(conv2_.backward(nn::backward_chain(sa_, dcat, dx_)), /*want_dx=*/false);
}

template class PctEncoder<float>;
template class PctEncoder<double>;

}  // namespace autorig::models
