#include "core/nn/fused_local_op.h"

#include "core/nn/gemm.h"

namespace autorig::nn {

template <class T>
FusedLocalOp<T>::FusedLocalOp(ParamStore<T>& store, const std::string& name, Index in, Index out)
    : store_(&store),
      d_(in / 2),
      w_(store.add(name + ".conv1.weight", out, in, Init::kUniformFanIn, in)),
      bn1_(store, name + ".bn1", out),
      conv2_(store, name + ".conv2", name + ".bn2", out, out, false, Activation::kReLU) {}

template <class T>
const Mat<T>& FusedLocalOp<T>::forward(const Mat<T>& feats, const SampleAndGroup<T>& group,
                                       Mode mode) {
  feats_ = &feats;
  group_ = &group;
  const auto w = store_->value(w_);
  const IndexVec& centres = group.centres();
  const Index groups = static_cast<Index>(centres.size()), k = group.nsample();
  fc_.resize(d_, groups);
  for (Index g = 0; g < groups; ++g) fc_.col(g) = feats.col(centres[static_cast<std::size_t>(g)]);
  wd_ = w.rightCols(d_) - w.leftCols(d_);
  matmul(store_->pool(), Op::kN, w.leftCols(d_), Op::kN, feats, p_);  // P = W1·f
  matmul(store_->pool(), Op::kN, wd_, Op::kN, fc_, q_);               // Q = (W2 − W1)·f(c)
  folded_ = mode == Mode::kInfer;
  if (folded_) {
    bn1_.inference_affine(scale_, shift_);
    p_ = (p_.array().colwise() * scale_.array()).colwise() + shift_.array();
    q_.array().colwise() *= scale_.array();
    gather(p_, q_, y1_folded_, /*relu=*/true);
    y1_ = &y1_folded_;
  } else {
    gather(p_, q_, z_, /*relu=*/false);
    y1_ = &bn1_.forward(z_, mode);
    activation_forward<T>(Activation::kReLU, *y1_, *y1_, store_->pool());
  }
  return pool_.forward(conv2_.forward(*y1_, mode), k, mode, store_->pool());
}

// out(:, g·K + j) = [max(·, 0) of] p(:, nbr(g·K + j)) + q(:, g)
template <class T>
void FusedLocalOp<T>::gather(const Mat<T>& p, const Mat<T>& q, Mat<T>& out, bool relu) const {
  const IndexVec& nbrs = group_->neighbours();
  const Index groups = q.cols(), k = group_->nsample();
  out.resize(p.rows(), groups * k);
  for (Index g = 0; g < groups; ++g)
    for (Index j = 0; j < k; ++j) {
      const Index col = g * k + j;
      if (relu)
        out.col(col) = (p.col(nbrs[static_cast<std::size_t>(col)]) + q.col(g)).cwiseMax(T(0));
      else
        out.col(col) = p.col(nbrs[static_cast<std::size_t>(col)]) + q.col(g);
    }
}

template <class T>
const Mat<T>& FusedLocalOp<T>::backward(const Mat<T>& dy) {
  if (folded_) {  // recompute the unfolded inference path, whose caches backward needs
    const auto w = store_->value(w_);
    matmul(store_->pool(), Op::kN, w.leftCols(d_), Op::kN, *feats_, p_);
    matmul(store_->pool(), Op::kN, wd_, Op::kN, fc_, q_);
    gather(p_, q_, z_, /*relu=*/false);
    y1_ = &bn1_.forward(z_, Mode::kInfer);
    activation_forward<T>(Activation::kReLU, *y1_, *y1_, store_->pool());
    folded_ = false;
  }
  const Mat<T>& dy1 = conv2_.backward(pool_.backward(dy));
  activation_backward<T>(Activation::kReLU, *y1_, dy1, dz_, store_->pool());
  const Mat<T>& dz = bn1_.backward(dz_);
  const IndexVec& centres = group_->centres();
  const IndexVec& nbrs = group_->neighbours();
  const Index groups = static_cast<Index>(centres.size()), k = group_->nsample();
  // H: dz scattered to the neighbour points; Gs: dz summed over each group.
  h_.setZero(dz.rows(), feats_->cols());
  gs_.setZero(dz.rows(), groups);
  for (Index g = 0; g < groups; ++g)
    for (Index j = 0; j < k; ++j) {
      const Index col = g * k + j;
      h_.col(nbrs[static_cast<std::size_t>(col)]) += dz.col(col);
      gs_.col(g) += dz.col(col);
    }
  // dW1 = H·fᵀ − Gs·f(c)ᵀ,  dW2 = Gs·f(c)ᵀ
  auto dw = store_->grad(w_);
  auto dw1 = dw.leftCols(d_);
  auto dw2 = dw.rightCols(d_);
  matmul(store_->pool(), Op::kN, h_, Op::kT, *feats_, dw1, T(1), T(1));
  matmul(store_->pool(), Op::kN, gs_, Op::kT, fc_, dw1, T(-1), T(1));
  matmul(store_->pool(), Op::kN, gs_, Op::kT, fc_, dw2, T(1), T(1));
  // df = W1ᵀ·H, plus (W2 − W1)ᵀ·Gs at the centres.
  const auto w = store_->value(w_);
  matmul(store_->pool(), Op::kT, w.leftCols(d_), Op::kN, h_, dfeats_);
  matmul(store_->pool(), Op::kT, wd_, Op::kN, gs_, dfc_);
  for (Index g = 0; g < groups; ++g) dfeats_.col(centres[static_cast<std::size_t>(g)]) += dfc_.col(g);
  return dfeats_;
}

template class FusedLocalOp<float>;
template class FusedLocalOp<double>;

}  // namespace autorig::nn
