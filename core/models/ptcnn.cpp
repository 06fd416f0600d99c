// The report's PTCNN networks (docs/models.md).
#include "core/models/ptcnn.h"

#include "core/nn/concat.h"
#include "core/nn/grouping.h"
#include "core/rig/skeleton.h"

#include <stdexcept>
#include <string>

namespace autorig::models {

using nn::Activation;

template <class T>
PtcnnSkeleton<T>::PtcnnSkeleton(const ModelConfig& c)
    : SkeletonModel<T>(c),
      rng_(c.seed ^ 0xD7095u),
      backbone_(this->params_, c),
      queries_id_(this->params_.add("joint_queries", c.fuse, c.num_joints, nn::Init::kNormal)),
      attention_(this->params_, "attention", c.fuse, c.heads, c.attn_dropout, &rng_),
      head0_(this->params_, "mlp_head.0", "", c.fuse, c.head_hidden, true, Activation::kReLU),
      head2_(this->params_, "mlp_head.2", c.head_hidden, 3, true) {
  this->params_.finalize(c.seed);
}

template <class T>
const Mat<T>& PtcnnSkeleton<T>::forward(const Mat<T>& points, Index batch, Mode mode) {
  const Mat<T>& fused = backbone_.forward(points, batch, mode);
  const auto q = this->params_.value(queries_id_);
  const Index j = q.cols();
  queries_.resize(q.rows(), batch * j);
  for (Index b = 0; b < batch; ++b) queries_.middleCols(b * j, j) = q;
  const Mat<T>& attended = attention_.forward(queries_, fused, batch, mode);  // fuse × (B·J)
  return head2_.forward(head0_.forward(attended, mode));
}

template <class T>
void PtcnnSkeleton<T>::backward(const Mat<T>& djoints) {
  attention_.backward(head0_.backward(head2_.backward(djoints)));
  auto dq = this->params_.grad(queries_id_);
  const Index j = dq.cols(), batch = queries_.cols() / j;
  for (Index b = 0; b < batch; ++b) dq += attention_.dquery().middleCols(b * j, j);
  backbone_.backward(attention_.dkv());
}

template <class T>
PtcnnNoAttnSkeleton<T>::PtcnnNoAttnSkeleton(const ModelConfig& c)
    : SkeletonModel<T>(c),
      rng_(c.seed ^ 0xD7095u),
      backbone_(this->params_, c),
      global_(this->params_, "backbone", c, &rng_),
      head_(this->params_, c) {
  this->params_.finalize(c.seed);
}

template <class T>
const Mat<T>& PtcnnNoAttnSkeleton<T>::forward(const Mat<T>& points, Index batch, Mode mode) {
  const Mat<T>& fused = backbone_.forward(points, batch, mode);
  const Mat<T>& pooled =
      pool_.forward(fused, backbone_.sampled_points(), mode, this->params_.pool());
  return head_.forward(global_.forward(pooled, mode), mode);
}

template <class T>
void PtcnnNoAttnSkeleton<T>::backward(const Mat<T>& djoints) {
  backbone_.backward(pool_.backward(global_.backward(head_.backward(djoints))));
}

template <class T>
PtcnnSkin<T>::PtcnnSkin(const ModelConfig& c, bool bone_prior)
    : SkinModel<T>(c),
      rng_(c.seed ^ 0xD7095u),
      backbone_(this->params_, c),
      vertex_mlp_(this->params_, "vertex_mlp", 3 + c.stem + c.fuse, c.skin_hidden, c.skin_feat),
      joint_mlp_(this->params_, "joint_mlp", 3 + c.fuse, c.skin_hidden, c.skin_feat),
      bone_distance_(rig::kParents) {
  if (bone_prior) {
    if (c.num_joints != rig::kNumJoints)
      throw std::invalid_argument("ptcnn-bone-skin: the bones are rig::kParents' " +
                                  std::to_string(rig::kNumJoints) + " joints, not " + std::to_string(c.num_joints));
    bone_scale_id_ = this->params_.add("bone_prior.scale", 1, 1, nn::Init::kZero);
  }
  this->params_.finalize(c.seed);
}

template <class T>
void PtcnnSkin<T>::interpolate(const Mat<T>& points, const Mat<T>& fused, Index batch) {
  const Index k = this->config_.interp_k;
  const Mat<T>& sampled = backbone_.sampled_xyz();  // 3 × (B·S)
  interp_idx_.resize(static_cast<std::size_t>(batch * n_ * k));
  interp_w_.resize(k, batch * n_);
  interp_.setZero(fused.rows(), batch * n_);
  for (Index b = 0; b < batch; ++b) {
    const auto cloud = sampled.middleCols(b * s_, s_);
    nn::knn<T>(cloud, points.middleCols(b * n_, n_), k, nearest_, &search_);  // n_·k
    for (Index p = 0; p < n_; ++p) {
      const Index col = b * n_ + p;
      T total = 0;
      for (Index i = 0; i < k; ++i) {
        const Index s = nearest_[static_cast<std::size_t>(p * k + i)];
        const T d2 = (cloud.col(s) - points.col(col)).squaredNorm();
        interp_w_(i, col) = T(1) / (d2 + T(1e-8));
        total += interp_w_(i, col);
        interp_idx_[static_cast<std::size_t>(col * k + i)] = b * s_ + s;
      }
      interp_w_.col(col) /= total;
      for (Index i = 0; i < k; ++i)
        interp_.col(col) += interp_w_(i, col) * fused.col(interp_idx_[static_cast<std::size_t>(col * k + i)]);
    }
  }
}

template <class T>
const Mat<T>& PtcnnSkin<T>::forward(const Mat<T>& points, const Mat<T>& joints, Index batch,
                                    Mode mode) {
  n_ = points.cols() / batch;
  j_ = joints.cols() / batch;
  s_ = backbone_.sampled_points();
  const Mat<T>& fused = backbone_.forward(points, batch, mode);  // fuse × (B·S)
  interpolate(points, fused, batch);
  nn::concat_rows<T>({&points, &backbone_.early_features(), &interp_}, vertex_in_);
  concat_broadcast<T>(joints, pool_.forward(fused, s_, mode, this->params_.pool()), j_, joint_in_);
  const Mat<T>& v = vertex_mlp_.forward(vertex_in_, mode);
  const Mat<T>& jf = joint_mlp_.forward(joint_in_, mode);
  if (!bone_scale_id_) return similarity_.forward(v, jf, batch, this->params_.pool());
  const T weight = kBonePriorUnit * this->params_.value(*bone_scale_id_)(0, 0);
  bone_bias_ = -weight * bone_distance_.forward(points, joints, batch);
  return similarity_.forward(v, jf, batch, this->params_.pool(), &bone_bias_);
}

template <class T>
const Mat<T>& PtcnnSkin<T>::backward(const Mat<T>& dskin) {
  similarity_.backward(dskin);
  const Mat<T>& dvin = vertex_mlp_.backward(similarity_.dv());
  const Mat<T>& djin = joint_mlp_.backward(similarity_.djf());
  const Index stem = backbone_.early_features().rows(), k = this->config_.interp_k;
  const Index fuse = dvin.rows() - 3 - stem;
  sum_broadcast_grad<T>(djin, 3, j_, dglobal_);
  dfused_ = pool_.backward(dglobal_);
  const auto dinterp = dvin.bottomRows(fuse);
  for (Index col = 0; col < dinterp.cols(); ++col)
    for (Index i = 0; i < k; ++i)
      dfused_.col(interp_idx_[static_cast<std::size_t>(col * k + i)]) += interp_w_(i, col) * dinterp.col(col);
  df0_ = dvin.middleRows(3, stem);
  backbone_.backward(dfused_, &df0_);
  djoints_ = djin.topRows(3);
  if (bone_scale_id_) {
    // bias = −unit·θ·D: dθ = −unit·Σ dbias ⊙ D, dD = −unit·θ·dbias.
    const Mat<T>& dbias = similarity_.dlogits();
    const T theta = this->params_.value(*bone_scale_id_)(0, 0);
    this->params_.grad(*bone_scale_id_)(0, 0) -= kBonePriorUnit * (dbias.array() * bone_distance_.distances().array()).sum();
    djoints_ += bone_distance_.backward(-kBonePriorUnit * theta * dbias);
  }
  return djoints_;
}

template class PtcnnSkeleton<float>;
template class PtcnnSkeleton<double>;
template class PtcnnNoAttnSkeleton<float>;
template class PtcnnNoAttnSkeleton<double>;
template class PtcnnSkin<float>;
template class PtcnnSkin<double>;

}  // namespace autorig::models
