// Joints as softmax-weighted votes of the points (the voting of RigNet and
// Make-It-Animatable): every point proposes a position for every joint — itself plus a
// predicted offset — and a per-joint softmax over the sample's points weighs the proposals.
//
//   votes: (4J) × (B·S)   rows [0, J): logits L_j; rows J + 3j + c: offset O_j coordinate c
//   xyz:   3 × (B·S)      the points X_s that vote
//   w_js = softmax over the S points of sample b of (L_js [+ bias_js])
//   joint(b, j) = Σ_s w_js · (X_s + O_js)  → joints 3 × (B·J)
//
// A translation of the cloud moves every proposal with it, so the joints follow the body
// instead of being regressed from one global code.  xyz is data (no gradient).
#pragma once

#include "core/nn/tensor.h"

namespace autorig::nn {

template <class T>
class JointVote {
 public:
  // Keeps pointers to votes and xyz for backward: both must stay alive and unchanged.
  // bias (optional): J × (B·S), added to the logits.  Throws std::invalid_argument on
  // shapes that do not fit (rows, columns, batch).
  const Mat<T>& forward(const Mat<T>& votes, const Mat<T>& xyz, Index batch, const Mat<T>* bias = nullptr);
  // djoints: 3 × (B·J) → d votes: (4J) × (B·S).  Its first J rows are also d bias.
  const Mat<T>& backward(const Mat<T>& djoints);

  // The softmax weights of the last forward: J × (B·S), each row of a sample sums to 1.
  const Mat<T>& weights() const { return w_; }
  const Mat<T>& output() const { return out_; }  // the joints of the last forward

 private:
  const Mat<T>* votes_ = nullptr;
  const Mat<T>* xyz_ = nullptr;
  Index batch_ = 0, joints_ = 0, points_ = 0;
  Mat<T> w_;       // J × (B·S)
  Mat<T> out_;     // 3 × (B·J)
  Mat<T> dvotes_;  // (4J) × (B·S)
  Vec<T> row_max_, row_sum_;  // J: the softmax of one sample (kept: inference allocates nothing)
};

}  // namespace autorig::nn
