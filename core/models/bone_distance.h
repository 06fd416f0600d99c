// Squared distance of every point to every joint's bones: the segments from the joint to
// each of its children (a leaf: the joint itself), the nearest one counting.  A geometric
// prior for skin networks: a vertex belongs to the bones it lies along.
//
//   points 3 × (B·N), joints 3 × (B·J) → D: J × (B·N),  D(j, b·N + n) = min_c |p − seg(j, c)|²
//
// Points are data (no gradient); the backward gives d joints (end-to-end training).  At a
// clamped segment end or between two equally near segments the derivative is one-sided.
#pragma once

#include "core/nn/tensor.h"

#include <span>
#include <vector>

namespace autorig::models {

template <class T>
class BoneDistance {
 public:
  // parents[j] < j, parents[0] = −1 (rig::kParents).
  explicit BoneDistance(std::span<const int> parents);

  const nn::Mat<T>& forward(const nn::Mat<T>& points, const nn::Mat<T>& joints, nn::Index batch);
  // dD: J × (B·N) → d joints: 3 × (B·J).
  const nn::Mat<T>& backward(const nn::Mat<T>& dd);
  const nn::Mat<T>& distances() const { return d_; }  // D of the last forward

 private:
  std::vector<std::vector<int>> bones_;  // per joint: its children, or itself for a leaf
  const nn::Mat<T>* points_ = nullptr;
  const nn::Mat<T>* joints_ = nullptr;
  nn::Index batch_ = 0;
  std::vector<int> nearest_;  // J × (B·N) column-major: the child of the nearest segment
  nn::Mat<T> t_;              // J × (B·N): where on that segment the nearest point is
  nn::Mat<T> d_, djoints_;
};

}  // namespace autorig::models
