#include "core/nn/activation.h"

#include "core/nn/shape_checks.h"
#include "core/nn/thread_pool.h"

namespace autorig::nn {
namespace {

// dx = y > 0 ? dy : slope · dy, with Eigen's packets: Eigen 3.4 does not vectorize
// select(), and this one loop was a fifth of a ptcnn training step.  dx may alias dy.
template <class T>
void gate_by_sign(const T* y, const T* dy, T* dx, Index n, T slope) {
  namespace ei = Eigen::internal;
  using P = typename ei::packet_traits<T>::type;
  constexpr Index kWidth = ei::packet_traits<T>::size;
  const P zero = ei::pset1<P>(T(0)), k = ei::pset1<P>(slope);
  Index i = 0;
  for (; i + kWidth <= n; i += kWidth) {
    const P g = ei::ploadu<P>(dy + i);
    const P positive = ei::pcmp_lt(zero, ei::ploadu<P>(y + i));
    ei::pstoreu(dx + i, slope == T(0) ? ei::pand(positive, g) : ei::pselect(positive, g, ei::pmul(k, g)));
  }
  for (; i < n; ++i) dx[i] = y[i] > T(0) ? dy[i] : slope == T(0) ? T(0) : slope * dy[i];
}

}  // namespace

template <class T>
void activation_forward(Activation act, const Mat<T>& x, Mat<T>& y, ThreadPool* pool) {
  if (act == Activation::kNone) {
    if (&x != &y) y = x;
    return;
  }
  if (&x != &y) y.resize(x.rows(), x.cols());
  for_ranges(pool, x.cols(), x.rows(), [&](std::int64_t c0, std::int64_t c1) {
    const auto in = x.middleCols(c0, c1 - c0);
    auto out = y.middleCols(c0, c1 - c0);
    if (act == Activation::kReLU) out = in.cwiseMax(T(0));
    else out = in.cwiseMax(T(kLeakySlope) * in);  // = x > 0 ? x : slope·x for 0 < slope < 1
  });
}

template <class T>
void activation_backward(Activation act, const Mat<T>& y, const Mat<T>& dy, Mat<T>& dx,
                         ThreadPool* pool) {
  switch (act) {
    case Activation::kNone:
      if (&dy != &dx) dx = dy;
      break;
    case Activation::kReLU:
    case Activation::kLeakyReLU:
      if (y.rows() != dy.rows() || y.cols() != dy.cols())
        throw std::invalid_argument("activation_backward: y " + dims(y.rows(), y.cols()) +
                                    " vs dy " + dims(dy.rows(), dy.cols()));
      if (&dx != &dy) dx.resize(dy.rows(), dy.cols());
      for_ranges(pool, dy.size(), 1, [&](std::int64_t b, std::int64_t e) {
        gate_by_sign(y.data() + b, dy.data() + b, dx.data() + b, e - b,
                     act == Activation::kReLU ? T(0) : T(kLeakySlope));
      });
      break;
  }
}

template <class T>
const Mat<T>& Dropout<T>::forward(const Mat<T>& x, Mode mode) {
  active_ = mode == Mode::kTrain && p_ > 0;
  if (!active_) {
    y_ = x;
    return y_;
  }
  mask_.resize(x.rows(), x.cols());
  const T keep_scale = T(1.0 / (1.0 - p_));
  for (Index i = 0; i < mask_.size(); ++i)
    mask_.data()[i] = rng_->uniform() < p_ ? T(0) : keep_scale;
  y_ = x.cwiseProduct(mask_);
  return y_;
}

template <class T>
const Mat<T>& Dropout<T>::backward(const Mat<T>& dy) {
  if (active_) {
    dx_ = dy.cwiseProduct(mask_);
  } else {
    dx_ = dy;
  }
  return dx_;
}

template void activation_forward<float>(Activation, const Mat<float>&, Mat<float>&, ThreadPool*);
template void activation_forward<double>(Activation, const Mat<double>&, Mat<double>&, ThreadPool*);
template void activation_backward<float>(Activation, const Mat<float>&, const Mat<float>&,
                                          Mat<float>&, ThreadPool*);
template void activation_backward<double>(Activation, const Mat<double>&, const Mat<double>&,
                                          Mat<double>&, ThreadPool*);
template class Dropout<float>;
template class Dropout<double>;

}  // namespace autorig::nn
