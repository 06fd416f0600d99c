// Max over groups of consecutive columns, with argmax routing for backward.
//   x: C × (G·n) → y: C × G,   y(c, g) = max_k x(c, g·n + k)
// Used as "max over points" (G = B, n = N) and Local_op's max over a group (G = B·S, n = K).
#pragma once

#include "core/nn/tensor.h"

#include <vector>

namespace autorig::nn {

class ThreadPool;

template <class T>
class MaxPoolGroups {
 public:
  // Inference skips the argmax bookkeeping; a backward after it recomputes the routing.
  // With a pool, groups (or, when there are few, rows) are split between its threads.
  const Mat<T>& forward(const Mat<T>& x, Index group_size, Mode mode = Mode::kTrain,
                        ThreadPool* pool = nullptr);
  // dy: C × G → dx: C × (G·n), zero except at the argmax of each (channel, group).
  const Mat<T>& backward(const Mat<T>& dy);

 private:
  // fn(g0, g1, r0, r1) over a split of groups × rows of y, on the pool when there is one.
  template <class Fn>
  void split(ThreadPool* pool, Index groups, Index rows, Fn&& fn) const;
  void track_argmax(const Mat<T>& x, ThreadPool* pool);
  void track_argmax_block(const Mat<T>& x, Index g0, Index g1, Index r0, Index r1);
  const Mat<T>* x_ = nullptr;
  bool have_argmax_ = false;
  Index n_ = 0, in_cols_ = 0;
  Eigen::Matrix<Index, Eigen::Dynamic, Eigen::Dynamic> argmax_;  // C × G: column in x
  Mat<T> y_, dx_;
};

}  // namespace autorig::nn
