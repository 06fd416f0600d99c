// The PTCNN backbone (prefix "backbone", docs/models.md):
//   points 3 × (B·N) → conv1/conv2 (stem)                      f0: stem × (B·N)
//   sample_and_group(npoint1, K) → gather_local_0              local1 × (B·S1)
//   sample_and_group(npoint2, K) → gather_local_1              local2 × (B·S2)
//   pt_last (4·local2) ⊕ feature_1 → conv_fuse (LeakyReLU)     F: fuse × (B·S2)
#pragma once

#include "core/models/blocks.h"
#include "core/nn/grouping.h"
#include "core/nn/fused_local_op.h"
#include "core/nn/point_transformer_last.h"

#include <string>

namespace autorig::models {

template <class T>
class PtcnnBackbone {
 public:
  PtcnnBackbone(nn::ParamStore<T>& store, const ModelConfig& c);

  const Mat<T>& forward(const Mat<T>& points, Index batch, Mode mode);  // → F
  // dF: fuse × (B·S2); df0 (optional): an extra gradient on f0, stem × (B·N).
  void backward(const Mat<T>& dfused, const Mat<T>* df0 = nullptr);

  const Mat<T>& early_features() const { return conv2_.output(); }  // f0
  const Mat<T>& sampled_xyz() const { return group2_.new_xyz(); }   // 3 × (B·S2)
  Index sampled_points() const { return group2_.npoint(); }

 private:
  nn::ParamStore<T>* store_;  // for its thread pool
  Index local2_;
  nn::ConvBnAct<T> conv1_, conv2_;
  nn::SampleAndGroup<T> group1_, group2_;
  nn::FusedLocalOp<T> local0_, local1_;  // Local_op on sample_and_group, fused
  nn::PointTransformerLast<T> pt_last_;
  nn::ConvBnAct<T> conv_fuse_;
  Mat<T> cat_, dfeat1_, df0_;
};

}  // namespace autorig::models
