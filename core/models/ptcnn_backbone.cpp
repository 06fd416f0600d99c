#include "core/models/ptcnn_backbone.h"

#include "core/nn/concat.h"

namespace autorig::models {

using nn::Activation;

template <class T>
PtcnnBackbone<T>::PtcnnBackbone(nn::ParamStore<T>& store, const ModelConfig& c)
    : store_(&store),
      local2_(c.local2),
      conv1_(store, "backbone.conv1", "backbone.bn1", 3, c.stem, false, Activation::kReLU),
      conv2_(store, "backbone.conv2", "backbone.bn2", c.stem, c.stem, false, Activation::kReLU),
      group1_(c.npoint1, c.nsample),
      group2_(c.npoint2, c.nsample),
      local0_(store, "backbone.gather_local_0", 2 * c.stem, c.local1),
      local1_(store, "backbone.gather_local_1", 2 * c.local1, c.local2),
      pt_last_(store, "backbone.pt_last", c.local2),
      conv_fuse_(store, "backbone.conv_fuse.0", "backbone.conv_fuse.1", 5 * c.local2, c.fuse, false,
                 Activation::kLeakyReLU) {}

template <class T>
const Mat<T>& PtcnnBackbone<T>::forward(const Mat<T>& points, Index batch, Mode mode) {
  const Mat<T>& f0 = conv2_.forward(conv1_.forward(points, mode), mode);
  group1_.sample(points, batch, store_->pool());
  const Mat<T>& feature0 = local0_.forward(f0, group1_, mode);
  group2_.sample(group1_.new_xyz(), batch, store_->pool());
  const Mat<T>& feature1 = local1_.forward(feature0, group2_, mode);
  const Mat<T>& pt = pt_last_.forward(feature1, group2_.new_xyz(), batch, mode);
  nn::concat_rows<T>({&pt, &feature1}, cat_);
  return conv_fuse_.forward(cat_, mode);
}

template <class T>
void PtcnnBackbone<T>::backward(const Mat<T>& dfused, const Mat<T>* df0) {
  const Mat<T>& dcat = conv_fuse_.backward(dfused);
  const Index c = local2_;
  dfeat1_ = pt_last_.backward(dcat.topRows(4 * c)) + dcat.bottomRows(c);
  const Mat<T>& dfeat0 = local1_.backward(dfeat1_);
  df0_ = local0_.backward(dfeat0);
  if (df0 != nullptr) df0_ += *df0;
  conv1_.backward(conv2_.backward(df0_), /*want_dx=*/false);
}

template class PtcnnBackbone<float>;
template class PtcnnBackbone<double>;

}  // namespace autorig::models
