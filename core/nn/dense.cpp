#include "core/nn/dense.h"

#include "core/nn/gemm.h"

#include <stdexcept>
#include <string>

namespace autorig::nn {

template <class T>
Dense<T>::Dense(ParamStore<T>& store, const std::string& name, Index in, Index out, bool bias)
    : store_(&store), in_(in), out_(out), has_bias_(bias) {
  w_ = store.add(name + ".weight", out, in, Init::kUniformFanIn, in);
  if (bias) b_ = store.add(name + ".bias", out, 1, Init::kUniformFanIn, in);
}

template <class T>
Mat<T>& Dense<T>::forward(const Mat<T>& x) {
  if (x.rows() != in_)
    throw std::invalid_argument("Dense: input has " + std::to_string(x.rows()) +
                                " channels, expected " + std::to_string(in_));
  x_ = &x;
  const T* bias = has_bias_ ? store_->value(b_).data() : nullptr;
  matmul(store_->pool(), Op::kN, store_->value(w_), Op::kN, x, y_, T(1), T(0), RowShiftAct<T>{bias});
  return y_;
}

template <class T>
Mat<T>& Dense<T>::forward(const Mat<T>& x, const Eigen::Ref<const Mat<T>>& residual) {
  if (x.rows() != in_ || residual.rows() != out_ || residual.cols() != x.cols())
    throw std::invalid_argument("Dense: input " + std::to_string(x.rows()) + " × " + std::to_string(x.cols()) +
                                " or residual " + std::to_string(residual.rows()) + " × " +
                                std::to_string(residual.cols()) + " does not fit " + std::to_string(out_) +
                                " × " + std::to_string(in_));
  x_ = &x;
  const T* bias = has_bias_ ? store_->value(b_).data() : nullptr;
  matmul(store_->pool(), Op::kN, store_->value(w_), Op::kN, x, y_, T(1), T(0),
         RowShiftAct<T>{.shift = bias, .add = residual.data(), .add_ld = residual.outerStride()});
  return y_;
}

template <class T>
const Mat<T>& Dense<T>::backward(const Mat<T>& dy, bool want_dx) {
  auto dw = store_->grad(w_);
  matmul(store_->pool(), Op::kN, dy, Op::kT, *x_, dw, T(1), T(1));
  if (has_bias_) store_->grad(b_).col(0) += dy.rowwise().sum();
  if (want_dx) {
    matmul(store_->pool(), Op::kT, store_->value(w_), Op::kN, dy, dx_);
  } else {
    dx_.resize(0, 0);
  }
  return dx_;
}

template class Dense<float>;
template class Dense<double>;

}  // namespace autorig::nn
