// Elementwise activations and dropout.  The activations' backward needs only the output
// (y > 0 ⇔ x > 0 for ReLU and LeakyReLU with a positive slope), so they can run in place.
#pragma once

#include "core/nn/rng.h"
#include "core/nn/tensor.h"

namespace autorig::nn {

enum class Activation { kNone, kReLU, kLeakyReLU };  // LeakyReLU slope 0.2 (conv_fuse)
inline constexpr double kLeakySlope = 0.2;

class ThreadPool;

// y = act(x); x and y may be the same matrix.  With a pool, split by columns.
template <class T>
void activation_forward(Activation act, const Mat<T>& x, Mat<T>& y, ThreadPool* pool = nullptr);
// dx = dy ⊙ act'(x), computed from y = act(x); dy and dx may be the same matrix.
template <class T>
void activation_backward(Activation act, const Mat<T>& y, const Mat<T>& dy, Mat<T>& dx,
                         ThreadPool* pool = nullptr);

// Inverted dropout with probability p; masks drawn from an injected generator so a run
// is reproducible.  Identity in inference or when p == 0.
template <class T>
class Dropout {
 public:
  Dropout(double p, Rng* rng) : p_(p), rng_(rng) {}
  const Mat<T>& forward(const Mat<T>& x, Mode mode);
  const Mat<T>& backward(const Mat<T>& dy);
  double p() const { return p_; }

 private:
  double p_;
  Rng* rng_;
  bool active_ = false;
  Mat<T> mask_;  // same shape as x: 0 or 1/(1−p)
  Mat<T> y_, dx_;
};

}  // namespace autorig::nn
