#include "core/nn/conv_bn_act.h"

#include "core/nn/gemm.h"

namespace autorig::nn {

template <class T>
ConvBnAct<T>::ConvBnAct(ParamStore<T>& store, const std::string& conv_name,
                        const std::string& bn_name, Index in, Index out, bool bias, Activation act)
    : conv_(store, conv_name, in, out, bias), act_(act) {
  if (!bn_name.empty()) bn_ = std::make_unique<BatchNorm<T>>(store, bn_name, out);
}

template <class T>
const Mat<T>& ConvBnAct<T>::forward(const Mat<T>& x, Mode mode) {
  x_ = &x;
  folded_ = bn_ && mode == Mode::kInfer;
  if (folded_) {
    // act(scale ⊙ (W·x + b) + shift) = act((diag(scale)·W)·x + (scale ⊙ b + shift))
    bn_->inference_affine(scale_, shift_);
    folded_w_ = scale_.asDiagonal() * conv_.weight();
    if (conv_.has_bias()) shift_ += scale_.cwiseProduct(conv_.bias().col(0));
    matmul(conv_.pool(), Op::kN, folded_w_, Op::kN, x, folded_y_, T(1), T(0),
           RowShiftAct<T>{shift_.data(), act_});
    y_ = &folded_y_;
    return folded_y_;
  }
  Mat<T>& z = conv_.forward(x);
  y_ = bn_ ? &bn_->forward(z, mode) : &z;
  activation_forward<T>(act_, *y_, *y_, conv_.pool());  // in place: backward needs only the output
  return *y_;
}

template <class T>
const Mat<T>& ConvBnAct<T>::backward(const Mat<T>& dy, bool want_dx) {
  if (folded_) {  // recompute the unfolded inference path, whose caches backward needs
    y_ = &bn_->forward(conv_.forward(*x_), Mode::kInfer);
    activation_forward<T>(act_, *y_, *y_);
    folded_ = false;
  }
  activation_backward<T>(act_, *y_, dy, dpre_, conv_.pool());
  return conv_.backward(bn_ ? bn_->backward(dpre_) : dpre_, want_dx);
}

template class ConvBnAct<float>;
template class ConvBnAct<double>;

}  // namespace autorig::nn
