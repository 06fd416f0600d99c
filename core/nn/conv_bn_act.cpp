#include "core/nn/conv_bn_act.h"

#include "core/nn/gemm.h"

#include <limits>
#include <stdexcept>
#include <string>

namespace autorig::nn {

template <class T>
ConvBnAct<T>::ConvBnAct(ParamStore<T>& store, const std::string& conv_name,
                        const std::string& bn_name, Index in, Index out, bool bias, Activation act)
    : conv_(store, conv_name, in, out, bias), act_(act) {
  if (!bn_name.empty()) bn_ = std::make_unique<BatchNorm<T>>(store, bn_name, out);
}

template <class T>
void ConvBnAct<T>::fold() {
  // act(scale ⊙ (W·x + b) + shift) = act((diag(scale)·W)·x + (scale ⊙ b + shift))
  if (bn_) {
    bn_->inference_affine(scale_, shift_);
  } else {
    scale_.setOnes(conv_.weight().rows());
    shift_.setZero(conv_.weight().rows());
  }
  folded_w_ = scale_.asDiagonal() * conv_.weight();
  if (conv_.has_bias()) shift_ += scale_.cwiseProduct(conv_.bias().col(0));
  folded_ = true;
}

template <class T>
const Mat<T>& ConvBnAct<T>::forward(const Mat<T>& x, Mode mode) {
  x_ = &x;
  folded_ = false;
  if (bn_ && mode == Mode::kInfer) {
    fold();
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
const Mat<T>& ConvBnAct<T>::forward_group_max(const Mat<T>& x, Index group) {
  if (group <= 0 || x.cols() % group != 0)
    throw std::invalid_argument("ConvBnAct: " + std::to_string(x.cols()) +
                                " columns do not split into groups of " + std::to_string(group));
  x_ = &x;
  fold();
  const Index out = folded_w_.rows();
  group_max_.setConstant(out, x.cols() / group, -std::numeric_limits<T>::infinity());
  folded_y_.resize(out, x.cols());  // scratch; the AVX-512 kernel does not even touch it
  matmul(conv_.pool(), Op::kN, folded_w_, Op::kN, x, folded_y_, T(1), T(0),
         RowShiftAct<T>{.shift = shift_.data(), .act = act_, .row_max = group_max_.data(),
                        .max_group = group, .max_ld = out, .c_is_scratch = true});
  y_ = &folded_y_;
  return group_max_;
}

template <class T>
const Mat<T>& ConvBnAct<T>::backward(const Mat<T>& dy, bool want_dx) {
  if (folded_) {  // recompute the unfolded inference path, whose caches backward needs
    Mat<T>& z = conv_.forward(*x_);
    y_ = bn_ ? &bn_->forward(z, Mode::kInfer) : &z;
    activation_forward<T>(act_, *y_, *y_);
    folded_ = false;
  }
  activation_backward<T>(act_, *y_, dy, dpre_, conv_.pool());
  return conv_.backward(bn_ ? bn_->backward(dpre_) : dpre_, want_dx);
}

template class ConvBnAct<float>;
template class ConvBnAct<double>;

}  // namespace autorig::nn
