#include "core/nn/pooling.h"

#include "core/nn/thread_pool.h"

#include <algorithm>
#include <stdexcept>

namespace autorig::nn {

template <class T>
template <class Fn>
void MaxPoolGroups<T>::split(ThreadPool* pool, Index groups, Index rows, Fn&& fn) const {
  // By groups when there are enough of them, else by rows in whole packets.
  const int threads = pool != nullptr ? pool->threads() : 1;
  if (groups >= 2 * threads) {
    for_ranges(pool, groups, rows * n_, [&](std::int64_t g0, std::int64_t g1) {
      fn(Index(g0), Index(g1), Index{0}, rows);
    });
    return;
  }
  constexpr Index kWidth = Eigen::internal::packet_traits<T>::size;
  const Index packets = (rows + kWidth - 1) / kWidth;
  for_ranges(pool, packets, groups * n_ * kWidth, [&](std::int64_t p0, std::int64_t p1) {
    fn(Index{0}, groups, std::min(rows, Index(p0) * kWidth), std::min(rows, Index(p1) * kWidth));
  });
}

template <class T>
const Mat<T>& MaxPoolGroups<T>::forward(const Mat<T>& x, Index group_size, Mode mode,
                                        ThreadPool* pool) {
  if (group_size <= 0 || x.cols() % group_size != 0)
    throw std::invalid_argument("MaxPoolGroups: " + std::to_string(x.cols()) +
                                " columns do not split into groups of " + std::to_string(group_size));
  n_ = group_size;
  in_cols_ = x.cols();
  x_ = &x;
  if (mode == Mode::kTrain) {
    track_argmax(x, pool);
    return y_;
  }
  // Inference: a vectorized max per group, no routing kept.
  const Index g = x.cols() / group_size;
  y_.resize(x.rows(), g);
  split(pool, g, x.rows(), [&](Index g0, Index g1, Index r0, Index r1) {
    for (Index gi = g0; gi < g1; ++gi)
      y_.col(gi).segment(r0, r1 - r0) =
          x.block(r0, gi * n_, r1 - r0, n_).rowwise().maxCoeff();
  });
  have_argmax_ = false;
  return y_;
}

template <class T>
void MaxPoolGroups<T>::track_argmax(const Mat<T>& x, ThreadPool* pool) {
  const Index c = x.rows(), g = x.cols() / n_;
  y_.resize(c, g);
  argmax_.resize(c, g);
  split(pool, g, c, [&](Index g0, Index g1, Index r0, Index r1) {
    track_argmax_block(x, g0, g1, r0, r1);
  });
  have_argmax_ = true;
}

// Groups [g0, g1), rows [r0, r1) of y_ and argmax_.
template <class T>
void MaxPoolGroups<T>::track_argmax_block(const Mat<T>& x, Index g0, Index g1, Index r0, Index r1) {
  namespace ei = Eigen::internal;
  using P = typename ei::packet_traits<T>::type;
  constexpr Index kWidth = ei::packet_traits<T>::size;
  const Index c = x.rows();
  // A column-by-column sweep (contiguous) with, per row, the running max and the offset k
  // of the column that holds it, k kept as a T in a packet (exact: groups are far smaller
  // than 2^24).  A strict > keeps the first index on ties, and NaN never wins.
  for (Index gi = g0; gi < g1; ++gi) {
    const T* first = x.data() + gi * n_ * c;
    T* best = y_.data() + gi * c;
    Index* arg = argmax_.data() + gi * c;
    Index r = r0;
    for (; r + kWidth <= r1; r += kWidth) {
      P max = ei::ploadu<P>(first + r), at = ei::pset1<P>(T(0));
      for (Index k = 1; k < n_; ++k) {
        const P v = ei::ploadu<P>(first + k * c + r);
        const P greater = ei::pcmp_lt(max, v);
        max = ei::pselect(greater, v, max);
        at = ei::pselect(greater, ei::pset1<P>(static_cast<T>(k)), at);
      }
      ei::pstoreu(best + r, max);
      alignas(64) T lanes[kWidth];
      ei::pstore(lanes, at);
      for (Index l = 0; l < kWidth; ++l) arg[r + l] = gi * n_ + static_cast<Index>(lanes[l]);
    }
    for (; r < r1; ++r) {
      T max = first[r];
      Index at = 0;
      for (Index k = 1; k < n_; ++k)
        if (first[k * c + r] > max) max = first[k * c + r], at = k;
      best[r] = max;
      arg[r] = gi * n_ + at;
    }
  }
}

template <class T>
const Mat<T>& MaxPoolGroups<T>::backward(const Mat<T>& dy) {
  if (!have_argmax_) track_argmax(*x_, nullptr);  // backward after an inference forward
  dx_.setZero(dy.rows(), in_cols_);
  for (Index gi = 0; gi < dy.cols(); ++gi)
    for (Index r = 0; r < dy.rows(); ++r) dx_(r, argmax_(r, gi)) += dy(r, gi);
  return dx_;
}

template class MaxPoolGroups<float>;
template class MaxPoolGroups<double>;

}  // namespace autorig::nn
