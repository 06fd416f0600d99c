#include "core/models/blocks.h"

#include "core/nn/gemm.h"
#include "core/nn/softmax.h"

#include <cmath>

namespace autorig::models {

using nn::Activation;

template <class T>
GlobalHead<T>::GlobalHead(nn::ParamStore<T>& store, const std::string& prefix,
                          const ModelConfig& c, nn::Rng* rng)
    : linear1_(store, prefix + ".linear1", prefix + ".bn6", c.fuse, c.hidden1, false, Activation::kReLU),
      dp1_(c.dropout, rng),
      linear2_(store, prefix + ".linear2", prefix + ".bn7", c.hidden1, c.hidden2, true, Activation::kReLU),
      dp2_(c.dropout, rng),
      linear3_(store, prefix + ".linear3", c.hidden2, c.feat, true) {}

template <class T>
const Mat<T>& GlobalHead<T>::forward(const Mat<T>& x, Mode mode) {
  const Mat<T>& h1 = dp1_.forward(linear1_.forward(x, mode), mode);
  const Mat<T>& h2 = dp2_.forward(linear2_.forward(h1, mode), mode);
  return linear3_.forward(h2);
}

template <class T>
const Mat<T>& GlobalHead<T>::backward(const Mat<T>& dy) {
  const Mat<T>& dh2 = dp2_.backward(linear3_.backward(dy));
  const Mat<T>& dh1 = dp1_.backward(linear2_.backward(dh2));
  return linear1_.backward(dh1);
}

template <class T>
JointRegressionHead<T>::JointRegressionHead(nn::ParamStore<T>& store, const ModelConfig& c)
    : joints_(c.num_joints),
      hidden_(store, "mlp.0", "mlp.1", c.feat, c.mlp_hidden, true, Activation::kReLU),
      out_(store, "mlp.3", c.mlp_hidden, 3 * c.num_joints, true) {}

template <class T>
const Mat<T>& JointRegressionHead<T>::forward(const Mat<T>& x, Mode mode) {
  const Mat<T>& flat = out_.forward(hidden_.forward(x, mode));  // 3J × B
  // (3J) × B and 3 × (B·J) are the same column-major memory (tensor.h).
  y_ = Eigen::Map<const Mat<T>>(flat.data(), 3, flat.cols() * joints_);
  return y_;
}

template <class T>
const Mat<T>& JointRegressionHead<T>::backward(const Mat<T>& djoints) {
  dflat_ = Eigen::Map<const Mat<T>>(djoints.data(), 3 * joints_, djoints.cols() / joints_);
  return hidden_.backward(out_.backward(dflat_));
}

template <class T>
MlpEncoder<T>::MlpEncoder(nn::ParamStore<T>& store, const std::string& prefix, Index in,
                          Index hidden, Index out)
    : l1_(store, prefix + ".encoder.0", prefix + ".encoder.1", in, hidden, true, Activation::kReLU),
      l2_(store, prefix + ".encoder.3", prefix + ".encoder.4", hidden, out, true, Activation::kReLU) {}

template <class T>
const Mat<T>& SimilaritySoftmax<T>::forward(const Mat<T>& v, const Mat<T>& jf, Index batch,
                                            nn::ThreadPool* pool, const Mat<T>* bias) {
  pool_ = pool;
  v_ = &v;
  jf_ = &jf;
  batch_ = batch;
  const Index n = v.cols() / batch, j = jf.cols() / batch;
  const T scale = T(1) / std::sqrt(T(v.rows()));
  skin_.resize(j, v.cols());
  for (Index b = 0; b < batch; ++b) {
    auto s = skin_.middleCols(b * n, n);
    if (bias != nullptr) s = bias->middleCols(b * n, n);
    nn::matmul(pool_, nn::Op::kT, jf.middleCols(b * j, j), nn::Op::kN, v.middleCols(b * n, n), s, scale,
               bias != nullptr ? T(1) : T(0));
    softmax_forward<T>(nn::Axis::kRows, s, s);
  }
  return skin_;
}

template <class T>
void SimilaritySoftmax<T>::backward(const Mat<T>& dskin) {
  const Mat<T>& v = *v_;
  const Mat<T>& jf = *jf_;
  const Index n = v.cols() / batch_, j = jf.cols() / batch_;
  const T scale = T(1) / std::sqrt(T(v.rows()));
  softmax_backward<T>(nn::Axis::kRows, skin_, dskin, dlogits_);
  dv_.resize(v.rows(), v.cols());
  djf_.resize(jf.rows(), jf.cols());
  for (Index b = 0; b < batch_; ++b) {
    const auto dl = dlogits_.middleCols(b * n, n);  // J × N
    auto dv = dv_.middleCols(b * n, n);
    auto djf = djf_.middleCols(b * j, j);
    nn::matmul(pool_, nn::Op::kN, jf.middleCols(b * j, j), nn::Op::kN, dl, dv, scale);
    nn::matmul(pool_, nn::Op::kN, v.middleCols(b * n, n), nn::Op::kT, dl, djf, scale);
  }
}

template <class T>
void concat_broadcast(const Mat<T>& top, const Mat<T>& per_sample, Index n, Mat<T>& out) {
  const Index batch = per_sample.cols();
  out.resize(top.rows() + per_sample.rows(), batch * n);
  out.topRows(top.rows()) = top;
  for (Index b = 0; b < batch; ++b)
    out.bottomRows(per_sample.rows()).middleCols(b * n, n).colwise() = per_sample.col(b);
}

template <class T>
void sum_broadcast_grad(const Mat<T>& d, Index row, Index n, Mat<T>& out) {
  const Index batch = d.cols() / n, rows = d.rows() - row;
  out.resize(rows, batch);
  for (Index b = 0; b < batch; ++b)
    out.col(b) = d.bottomRows(rows).middleCols(b * n, n).rowwise().sum();
}

#define AUTORIG_INSTANTIATE(T)                                                      \
  template class GlobalHead<T>;                                                     \
  template class JointRegressionHead<T>;                                            \
  template class MlpEncoder<T>;                                                     \
  template class SimilaritySoftmax<T>;                                              \
  template void concat_broadcast<T>(const Mat<T>&, const Mat<T>&, Index, Mat<T>&);  \
  template void sum_broadcast_grad<T>(const Mat<T>&, Index, Index, Mat<T>&);
AUTORIG_INSTANTIATE(float)
AUTORIG_INSTANTIATE(double)
#undef AUTORIG_INSTANTIATE

}  // namespace autorig::models
