// BatchNorm1d over the columns of a C × M activation (M = B·N: PyTorch's statistics
// over batch and points for a (B, C, N) tensor).
//   training:  batch mean/variance (biased) normalize; running statistics updated with
//              momentum 0.1 using the unbiased variance, as PyTorch does;
//   inference: running statistics.
// Parameters: weight, bias (C × 1).  Buffers: running_mean, running_var (C × 1).
// Synchronized BatchNorm: when the store has a BatchStatReducer (batch_stat_reducer.h),
// training statistics (forward: Σx, Σ(x − μ)², the column count; backward: Σdy, Σdy·x̂)
// are summed over all ranks, so every rank normalizes with the global batch's statistics.
#pragma once

#include "core/nn/param_store.h"
#include "core/nn/tensor.h"

#include <string>

namespace autorig::nn {

template <class T>
class BatchNorm {
 public:
  static constexpr double kEps = 1e-5;
  static constexpr double kMomentum = 0.1;

  BatchNorm(ParamStore<T>& store, const std::string& name, Index channels);

  // x: C × M → C × M.
  // Returns the layer's own output buffer (callers may apply an activation in place).
  Mat<T>& forward(const Mat<T>& x, Mode mode);
  // dy: C × M → dx: C × M; accumulates dweight, dbias.
  const Mat<T>& backward(const Mat<T>& dy);

  const Mat<T>& output() const { return y_; }
  // Inference as an affine map per channel: y = scale ⊙ x + shift (running statistics).
  void inference_affine(Vec<T>& scale, Vec<T>& shift);

 private:
  ParamStore<T>* store_;
  Index channels_;
  TensorId weight_, bias_, running_mean_, running_var_;
  Mode mode_ = Mode::kInfer;
  const Mat<T>* x_ = nullptr;  // inference: x̂ is recomputed from x in backward
  Mat<T> xhat_;     // C × M, normalized input
  Vec<T> inv_std_;  // C
  Vec<T> mean_, var_, scale_, shift_;  // C: batch statistics (backward: the two channel means), γ/σ, β − μγ/σ
  Mat<T> y_, dx_;
  Mat<T> part_, part_xy_;  // C × blocks: scratch of the blocked channel sums
  Eigen::VectorXd stats_;  // reduced sums (synchronized mode)
  double total_ = 0;       // columns over all ranks in the last training forward
};

}  // namespace autorig::nn
