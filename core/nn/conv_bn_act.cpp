#include "core/nn/conv_bn_act.h"

#include "core/nn/gemm.h"
#include "core/nn/thread_pool.h"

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
  // act(scale ⊙ (W·x + b) + shift) = act(scale ⊙ (W·x) + (scale ⊙ b + shift)): the scale goes
  // to the GEMM's finish (an FMA), so the weights are used as they are, not copied scaled.
  if (bn_) {
    bn_->inference_affine(scale_, shift_);
  } else {
    scale_.setOnes(conv_.out());
    shift_.setZero(conv_.out());
  }
  if (conv_.has_bias()) shift_ += scale_.cwiseProduct(conv_.bias().col(0));
}

template <class T>
RowShiftAct<T> ConvBnAct<T>::folded_finish() const {
  return RowShiftAct<T>{.shift = shift_.data(), .act = act_, .scale = scale_.data()};
}

template <class T>
const Mat<T>& ConvBnAct<T>::forward(const Mat<T>& x, Mode mode) {
  x_ = &x;
  folded_ = false;
  if (bn_ && mode == Mode::kInfer) {
    fold();
    folded_ = true;
    matmul(conv_.pool(), Op::kN, conv_.weight(), Op::kN, x, folded_y_, T(1), T(0), folded_finish());
    y_ = &folded_y_;
    return folded_y_;
  }
  Mat<T>& z = conv_.forward(x);
  y_ = bn_ ? &bn_->forward(z, mode) : &z;
  activation_forward<T>(act_, *y_, *y_, conv_.pool());  // in place: backward needs only the output
  return *y_;
}

template <class T>
void ConvBnAct<T>::forward_residual(const Mat<T>& x, const Eigen::Ref<const Mat<T>>& residual, Mode mode,
                                    Eigen::Ref<Mat<T>> out) {
  const Index rows = conv_.out(), cols = x.cols();
  if (residual.rows() != rows || residual.cols() != cols || out.rows() != rows || out.cols() != cols)
    throw std::invalid_argument("ConvBnAct: the residual and the output must be " + std::to_string(rows) +
                                " × " + std::to_string(cols));
  if (!(bn_ && mode == Mode::kInfer)) {
    const Mat<T>& y = forward(x, mode);
    for_ranges(conv_.pool(), cols, rows, [&](std::int64_t c0, std::int64_t c1) {
      out.middleCols(c0, c1 - c0) = y.middleCols(c0, c1 - c0) + residual.middleCols(c0, c1 - c0);
    });
    return;
  }
  x_ = &x;
  fold();
  folded_ = true;
  RowShiftAct<T> finish = folded_finish();
  finish.add = residual.data();
  finish.add_ld = residual.outerStride();
  const auto w = conv_.weight();
  gemm(conv_.pool(), Op::kN, Op::kN, rows, cols, x.rows(), T(1), w.data(), w.outerStride(), x.data(),
       x.outerStride(), T(0), out.data(), out.outerStride(), finish);
  y_ = nullptr;
}

template <class T>
const Mat<T>& ConvBnAct<T>::forward_group_max(const Mat<T>& x, Index group) {
  if (group <= 0 || x.cols() % group != 0)
    throw std::invalid_argument("ConvBnAct: " + std::to_string(x.cols()) +
                                " columns do not split into groups of " + std::to_string(group));
  x_ = &x;
  fold();
  folded_ = true;
  const Index out = conv_.out();
  group_max_.setConstant(out, x.cols() / group, -std::numeric_limits<T>::infinity());
  folded_y_.resize(out, x.cols());  // scratch; the AVX-512 kernel does not even touch it
  RowShiftAct<T> finish = folded_finish();
  finish.row_max = group_max_.data();
  finish.max_group = group;
  finish.max_ld = out;
  finish.c_is_scratch = true;
  matmul(conv_.pool(), Op::kN, conv_.weight(), Op::kN, x, folded_y_, T(1), T(0), finish);
  y_ = nullptr;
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
