// The recurring block  act(BN(W·x [+ b]))  of every network here (Conv+BN+ReLU,
// conv_fuse's Conv+BN+LeakyReLU, MLP layers).  bn_name empty → no BatchNorm.
//   x: in × M → y: out × M
#pragma once

#include "core/nn/activation.h"
#include "core/nn/batchnorm.h"
#include "core/nn/dense.h"
#include "core/nn/gemm.h"

#include <memory>
#include <string>

namespace autorig::nn {

template <class T>
class ConvBnAct {
 public:
  ConvBnAct(ParamStore<T>& store, const std::string& conv_name, const std::string& bn_name,
            Index in, Index out, bool bias, Activation act);

  const Mat<T>& forward(const Mat<T>& x, Mode mode);
  // dy: out × M → dx: in × M (empty when want_dx is false).
  const Mat<T>& backward(const Mat<T>& dy, bool want_dx = true);
  // out = act(BN(W·x [+ b])) + residual (out × M; out may be a block of a larger matrix).
  // Inference adds the residual in the GEMM's finish and never stores the block's own
  // output (output() is then undefined; a backward recomputes it); training adds it after.
  void forward_residual(const Mat<T>& x, const Eigen::Ref<const Mat<T>>& residual, Mode mode,
                        Eigen::Ref<Mat<T>> out);
  // Inference only: the maxima of the output over groups of `group` consecutive columns,
  // out × (M / group), taken in the GEMM's finish, so the output itself is never stored
  // (output() is then undefined until the next forward; a backward recomputes it).
  const Mat<T>& forward_group_max(const Mat<T>& x, Index group);
  const Mat<T>& output() const { return *y_; }
  ThreadPool* pool() const { return conv_.pool(); }

  // The inference block as one product and its finish, act(scale ⊙ (W·x) + shift) with the
  // BN folded into scale and shift, for callers that run the product themselves (by sample).
  // Valid until the next call.
  struct Folded {
    MatMap<T> weight;     // out × in
    const Vec<T>& scale;  // out
    const Vec<T>& shift;  // out
    Activation act;
  };
  Folded folded_inference() {
    fold();
    return {conv_.weight(), scale_, shift_, act_};
  }

 private:
  Dense<T> conv_;
  std::unique_ptr<BatchNorm<T>> bn_;
  Activation act_;
  Mat<T>* y_ = nullptr;  // the BN (or conv) output buffer, activated in place
  // Inference with BN folds it into the GEMM's finish (scale, shift, activation): one GEMM.
  // A backward after such a forward (tests only) first recomputes the unfolded path.
  const Mat<T>* x_ = nullptr;
  bool folded_ = false;
  void fold();  // scale_, shift_ from the current parameters
  RowShiftAct<T> folded_finish() const;  // act(scale_ ⊙ c + shift_)
  Mat<T> folded_y_, group_max_;
  Vec<T> scale_, shift_;
  Mat<T> dpre_;
};

}  // namespace autorig::nn
