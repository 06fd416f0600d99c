// The organizers' Point_Transformer encoder (prefix "transformer" or "pct"):
//   points 3 × (B·N) → conv1/bn1/ReLU → conv2/bn2/ReLU (embed) → sa1..sa4 on the raw xyz
//   → [x1..x4] (4·embed) → conv_fuse (fuse, BN, LeakyReLU) → max over N → GlobalHead → feat × B
#pragma once

#include "core/models/blocks.h"
#include "core/nn/conv_bn_act_max.h"
#include "core/nn/offset_attention.h"

#include <array>
#include <memory>
#include <string>

namespace autorig::models {

template <class T>
class PctEncoder {
 public:
  PctEncoder(nn::ParamStore<T>& store, const std::string& prefix, const ModelConfig& c, nn::Rng* rng);
  const Mat<T>& forward(const Mat<T>& points, Index batch, Mode mode);  // → feat × B
  void backward(const Mat<T>& dfeat);                                    // points are data

 private:
  nn::ConvBnAct<T> conv1_, conv2_;
  std::array<std::unique_ptr<nn::OffsetAttention<T>>, 4> sa_;
  nn::ConvBnActMax<T> fuse_max_;  // conv_fuse and the max over points
  GlobalHead<T> head_;
  Index n_ = 0;
  Mat<T> cat_, dx_;
};

}  // namespace autorig::models
