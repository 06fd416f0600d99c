// pct-baseline-skeleton and pct-baseline-skin: the organizers' SimpleSkeletonModel and
// SimpleSkinModel (docs/models.md).
#include "core/models/pct_baseline.h"

#include "core/nn/activation.h"

namespace autorig::models {

template <class T>
PctBaselineSkeleton<T>::PctBaselineSkeleton(const ModelConfig& c)
    : SkeletonModel<T>(c),
      rng_(c.seed ^ 0xD7095u),
      encoder_(this->params_, "transformer", c, &rng_),
      head_(this->params_, c) {
  this->params_.finalize(c.seed);
}

template <class T>
const Mat<T>& PctBaselineSkeleton<T>::forward(const Mat<T>& points, Index batch, Mode mode) {
  return head_.forward(encoder_.forward(points, batch, mode), mode);
}

template <class T>
void PctBaselineSkeleton<T>::backward(const Mat<T>& djoints) {
  encoder_.backward(head_.backward(djoints));
}

template <class T>
PctBaselineSkin<T>::PctBaselineSkin(const ModelConfig& c)
    : SkinModel<T>(c),
      rng_(c.seed ^ 0xD7095u),
      encoder_(this->params_, "pct", c, &rng_),
      vertex_mlp_(this->params_, "vertex_mlp", 3, c.feat, c.mlp_hidden, c.feat),
      joint_mlp_(this->params_, "joint_mlp", 3, c.feat, c.mlp_hidden, c.feat) {
  this->params_.finalize(c.seed);
}

template <class T>
const Mat<T>& PctBaselineSkin<T>::forward(const Mat<T>& points, const Mat<T>& joints, Index batch,
                                          Mode mode) {
  nn::activation_forward<T>(nn::Activation::kReLU, encoder_.forward(points, batch, mode), latent_);
  const Mat<T>& v = vertex_mlp_.forward(points, latent_, mode);  // feat × (B·N)
  const Mat<T>& jf = joint_mlp_.forward(joints, latent_, mode);  // feat × (B·J)
  return similarity_.forward(v, jf, batch, this->params_.pool());
}

template <class T>
const Mat<T>& PctBaselineSkin<T>::backward(const Mat<T>& dskin) {
  similarity_.backward(dskin);
  vertex_mlp_.backward(similarity_.dv(), false);
  joint_mlp_.backward(similarity_.djf(), true);
  dlatent_ = vertex_mlp_.dg() + joint_mlp_.dg();
  nn::activation_backward<T>(nn::Activation::kReLU, latent_, dlatent_, dlatent_);
  encoder_.backward(dlatent_);
  return joint_mlp_.dp();
}

template class PctBaselineSkeleton<float>;
template class PctBaselineSkeleton<double>;
template class PctBaselineSkin<float>;
template class PctBaselineSkin<double>;

}  // namespace autorig::models
