#include "core/models/ptcnn_vote.h"

namespace autorig::models {

template <class T>
PtcnnVoteSkeleton<T>::PtcnnVoteSkeleton(const ModelConfig& c, bool refine)
    : SkeletonModel<T>(c),
      backbone_(this->params_, c),
      hidden_(this->params_, "vote_head.0", "vote_head.1", c.fuse, c.head_hidden, false,
              nn::Activation::kReLU),
      votes_(this->params_, "vote_head.3", c.head_hidden, 4 * c.num_joints, true) {
  if (refine) refine_votes_.emplace(this->params_, "refine_head.3", c.head_hidden, 4 * c.num_joints, true);
  this->params_.finalize(c.seed);
}

template <class T>
const Mat<T>& PtcnnVoteSkeleton<T>::forward(const Mat<T>& points, Index batch, Mode mode) {
  const Mat<T>& fused = backbone_.forward(points, batch, mode);  // fuse × (B·S2)
  const Mat<T>& h = hidden_.forward(fused, mode);                 // head_hidden × (B·S2)
  const Mat<T>& xyz = backbone_.sampled_xyz();                    // 3 × (B·S2)
  const Mat<T>& coarse = vote_.forward(votes_.forward(h), xyz, batch);
  if (!refine_votes_) return coarse;
  const Index J = coarse.cols() / batch, S = xyz.cols() / batch;
  locality_.resize(J, batch * S);
  for (Index b = 0; b < batch; ++b)
    for (Index j = 0; j < J; ++j)
      locality_.block(j, b * S, 1, S) =
          -kRefineKappa * (xyz.middleCols(b * S, S).colwise() - coarse.col(b * J + j)).colwise().squaredNorm();
  return refine_vote_.forward(refine_votes_->forward(h), xyz, batch, &locality_);
}

template <class T>
void PtcnnVoteSkeleton<T>::backward(const Mat<T>& djoints) {
  if (!refine_votes_) {
    backbone_.backward(hidden_.backward(votes_.backward(vote_.backward(djoints))));
    return;
  }
  const Mat<T>& dvotes2 = refine_vote_.backward(djoints);  // its first J rows: d locality
  const Mat<T>& xyz = backbone_.sampled_xyz();
  const Index J = dvotes2.rows() / 4, batch = djoints.cols() / J, S = xyz.cols() / batch;
  // bias_js = −κ|x_s − ĵ_j|²  ⇒  dĵ_j = −2κ Σ_s dbias_js (ĵ_j − x_s).
  const Mat<T>& coarse = vote_.output();
  dcoarse_.resize(3, batch * J);
  for (Index b = 0; b < batch; ++b)
    for (Index j = 0; j < J; ++j) {
      const auto g = dvotes2.block(j, b * S, 1, S);  // 1 × S
      dcoarse_.col(b * J + j) =
          -T(2) * kRefineKappa * (coarse.col(b * J + j) * g.sum() - xyz.middleCols(b * S, S) * g.transpose());
    }
  dhidden_ = refine_votes_->backward(dvotes2);
  dhidden_ += votes_.backward(vote_.backward(dcoarse_));
  backbone_.backward(hidden_.backward(dhidden_));
}

template class PtcnnVoteSkeleton<float>;
template class PtcnnVoteSkeleton<double>;

}  // namespace autorig::models
