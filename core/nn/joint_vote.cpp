#include "core/nn/joint_vote.h"

#include <stdexcept>
#include <string>

namespace autorig::nn {

template <class T>
const Mat<T>& JointVote<T>::forward(const Mat<T>& votes, const Mat<T>& xyz, Index batch, const Mat<T>* bias) {
  if (batch <= 0 || votes.rows() % 4 != 0 || votes.rows() == 0 || xyz.rows() != 3 ||
      votes.cols() != xyz.cols() || xyz.cols() % batch != 0 ||
      (bias != nullptr && (bias->rows() != votes.rows() / 4 || bias->cols() != votes.cols())))
    throw std::invalid_argument("JointVote: votes " + std::to_string(votes.rows()) + "x" +
                                std::to_string(votes.cols()) + " and xyz " +
                                std::to_string(xyz.rows()) + "x" + std::to_string(xyz.cols()) +
                                " (and the bias) do not fit (4J x B*S, 3 x B*S, J x B*S) for batch " +
                                std::to_string(batch));
  votes_ = &votes;
  xyz_ = &xyz;
  batch_ = batch;
  joints_ = votes.rows() / 4;
  points_ = xyz.cols() / batch;
  const Index J = joints_, S = points_;
  w_.resize(J, batch * S);
  out_.resize(3, batch * J);
  for (Index b = 0; b < batch; ++b) {
    auto w = w_.middleCols(b * S, S);  // J × S: the logits, then their softmax
    w = votes.block(0, b * S, J, S);
    if (bias != nullptr) w += bias->middleCols(b * S, S);
    row_max_ = w.rowwise().maxCoeff();
    w = (w.colwise() - row_max_).array().exp();
    row_sum_ = w.rowwise().sum();
    w.array().colwise() /= row_sum_.array();
    const auto x = xyz.middleCols(b * S, S);  // 3 × S
    for (Index j = 0; j < J; ++j) {
      const auto offsets = votes.block(J + 3 * j, b * S, 3, S);  // 3 × S
      out_.col(b * J + j).noalias() = (x + offsets) * w.row(j).transpose();
    }
  }
  return out_;
}

template <class T>
const Mat<T>& JointVote<T>::backward(const Mat<T>& djoints) {
  const Index J = joints_, S = points_;
  if (votes_ == nullptr || djoints.rows() != 3 || djoints.cols() != batch_ * J)
    throw std::invalid_argument("JointVote::backward: djoints must be 3 x B*J after a forward");
  dvotes_.resize(4 * J, batch_ * S);
  Eigen::Matrix<T, 1, Eigen::Dynamic> dw(S);
  for (Index b = 0; b < batch_; ++b) {
    const auto x = xyz_->middleCols(b * S, S);
    const auto w = w_.middleCols(b * S, S);
    for (Index j = 0; j < J; ++j) {
      const auto g = djoints.col(b * J + j);  // 3
      const auto offsets = votes_->block(J + 3 * j, b * S, 3, S);
      // d offsets = w_js · g;  d w_js = g · (X_s + O_js);  d L = w ⊙ (dw − Σ_s w dw),
      // where Σ_s w_js (g · P_js) = g · joint.
      dvotes_.block(J + 3 * j, b * S, 3, S).noalias() = g * w.row(j);
      dw.noalias() = g.transpose() * (x + offsets);
      const T mean = g.dot(out_.col(b * J + j));
      dvotes_.block(j, b * S, 1, S) = w.row(j).array() * (dw.array() - mean);
    }
  }
  return dvotes_;
}

template class JointVote<float>;
template class JointVote<double>;

}  // namespace autorig::nn
