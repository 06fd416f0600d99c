#include "core/models/point_latent_mlp.h"

#include "core/nn/activation.h"
#include "core/nn/gemm.h"

#include <stdexcept>

namespace autorig::models {

using nn::Activation;
using nn::Op;
using nn::RowShiftAct;

template <class T>
PointLatentMlp<T>::PointLatentMlp(nn::ParamStore<T>& store, const std::string& prefix,
                                  Index point_dims, Index latent_dims, Index hidden, Index out)
    : store_(&store),
      point_dims_(point_dims),
      latent_dims_(latent_dims),
      hidden_(hidden),
      // The order and initialization of ConvBnAct(prefix.encoder.0, prefix.encoder.1).
      w_(store.add(prefix + ".encoder.0.weight", hidden, point_dims + latent_dims,
                   nn::Init::kUniformFanIn, point_dims + latent_dims)),
      b_(store.add(prefix + ".encoder.0.bias", hidden, 1, nn::Init::kUniformFanIn,
                   point_dims + latent_dims)),
      bn_(store, prefix + ".encoder.1", hidden),
      l2_(store, prefix + ".encoder.3", prefix + ".encoder.4", hidden, out, true,
          Activation::kReLU) {}

template <class T>
void PointLatentMlp<T>::first_layer(Mode mode) {
  nn::ThreadPool* pool = store_->pool();
  auto w = store_->value(w_);
  const Index batch = g_->cols();
  // per_sample_ = W_g·g + b, then z_ = W_p·p + per_sample_ broadcast over each sample.
  nn::matmul(pool, Op::kN, w.rightCols(latent_dims_), Op::kN, *g_, per_sample_);
  per_sample_.colwise() += store_->value(b_).col(0);
  z_.resize(hidden_, p_->cols());
  for (Index b = 0; b < batch; ++b) {
    auto zb = z_.middleCols(b * n_, n_);
    nn::matmul(pool, Op::kN, w.leftCols(point_dims_), Op::kN, p_->middleCols(b * n_, n_), zb,
               T(1), T(0), RowShiftAct<T>{per_sample_.col(b).data()});
  }
  h_ = &bn_.forward(z_, mode);
  nn::activation_forward<T>(Activation::kReLU, *h_, *h_, pool);
}

template <class T>
const Mat<T>& PointLatentMlp<T>::forward(const Mat<T>& p, const Mat<T>& g, Mode mode) {
  if (p.rows() != point_dims_ || g.rows() != latent_dims_ || g.cols() <= 0 ||
      p.cols() % g.cols() != 0)
    throw std::invalid_argument("PointLatentMlp: inconsistent shapes");
  p_ = &p;
  g_ = &g;
  n_ = p.cols() / g.cols();
  folded_ = mode == Mode::kInfer;
  if (!folded_) {
    first_layer(mode);
    return l2_.forward(*h_, mode);
  }
  // ReLU(scale ⊙ (W_p·p + W_g·g + b) + shift) = ReLU((diag(scale)·W_p)·p + c_b) with
  // c_b = scale ⊙ (W_g·g_b + b) + shift: one GEMM over the points with c_b as its finish.
  nn::ThreadPool* pool = store_->pool();
  auto w = store_->value(w_);
  bn_.inference_affine(scale_, shift_);
  folded_wp_ = scale_.asDiagonal() * w.leftCols(point_dims_);
  nn::matmul(pool, Op::kN, w.rightCols(latent_dims_), Op::kN, g, per_sample_);
  per_sample_.colwise() += store_->value(b_).col(0);
  per_sample_ = (scale_.asDiagonal() * per_sample_).colwise() + shift_;
  z_.resize(hidden_, p.cols());
  for (Index b = 0; b < g.cols(); ++b) {
    auto zb = z_.middleCols(b * n_, n_);
    nn::matmul(pool, Op::kN, folded_wp_, Op::kN, p.middleCols(b * n_, n_), zb, T(1), T(0),
               RowShiftAct<T>{per_sample_.col(b).data(), Activation::kReLU});
  }
  return l2_.forward(z_, mode);
}

template <class T>
void PointLatentMlp<T>::backward(const Mat<T>& dy, bool want_dp) {
  if (folded_) {  // a backward after an inference forward (tests): the unfolded path
    first_layer(Mode::kInfer);
    l2_.forward(*h_, Mode::kInfer);
    folded_ = false;
  }
  nn::ThreadPool* pool = store_->pool();
  const Mat<T>& dh = l2_.backward(dy);
  nn::activation_backward<T>(Activation::kReLU, *h_, dh, dpre_, pool);
  const Mat<T>& dz = bn_.backward(dpre_);  // hidden × (B·n)
  auto w = store_->value(w_);
  auto dw = store_->grad(w_);
  const Index batch = g_->cols();
  auto dwp = dw.leftCols(point_dims_);
  nn::matmul(pool, Op::kN, dz, Op::kT, *p_, dwp, T(1), T(1));  // dW_p += dz·pᵀ
  dsum_.resize(hidden_, batch);
  for (Index b = 0; b < batch; ++b) dsum_.col(b) = dz.middleCols(b * n_, n_).rowwise().sum();
  auto dwg = dw.rightCols(latent_dims_);
  nn::matmul(pool, Op::kN, dsum_, Op::kT, *g_, dwg, T(1), T(1));  // dW_g += (Σ dz)·gᵀ
  store_->grad(b_).col(0) += dsum_.rowwise().sum();
  nn::matmul(pool, Op::kT, w.rightCols(latent_dims_), Op::kN, dsum_, dg_);  // dg = W_gᵀ·Σ dz
  if (want_dp) nn::matmul(pool, Op::kT, w.leftCols(point_dims_), Op::kN, dz, dp_);
  else dp_.resize(0, 0);
}

template class PointLatentMlp<float>;
template class PointLatentMlp<double>;

}  // namespace autorig::models
