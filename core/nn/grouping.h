// Point sampling and grouping for the PTCNN backbone (docs/models.md).
#pragma once

#include "core/nn/tensor.h"

#include <vector>

namespace autorig::nn {

class ThreadPool;

// Working memory of the searches below, kept by the caller between calls so that a
// steady-state forward pass allocates nothing.
template <class T>
struct SearchScratch {
  Vec<T> dist;     // N
  IndexVec order;  // ≤ N: knn's candidates
  Eigen::Matrix<T, Eigen::Dynamic, 3> soa;  // N × 3: the cloud by coordinate, for SIMD distances
  IndexVec picks;  // SampleAndGroup: one sample's FPS picks / neighbours
};

// Farthest point sampling of one sample's cloud xyz (3 × N): S indices into [0, N),
// starting at `start`, the first index on ties — deterministic for a given start.
template <class T>
void farthest_point_sample(const Eigen::Ref<const Mat<T>>& xyz, Index count, IndexVec& out,
                           Index start = 0, SearchScratch<T>* scratch = nullptr);

// For every centre (3 × S) the k points of xyz (3 × N) with the smallest squared
// distance, ascending, ties by lower index.  out: S·k, entry s·k + j.
template <class T>
void knn(const Eigen::Ref<const Mat<T>>& xyz, const Eigen::Ref<const Mat<T>>& centres, Index k,
         IndexVec& out, SearchScratch<T>* scratch = nullptr);

// sample_and_group(npoint S, nsample K):
//   xyz: 3 × (B·N), feats: D × (B·N)
//   → grouped: 2D × (B·S·K), column (b·S + s)·K + k = [f(neighbour) − f(centre); f(centre)]
//     new_xyz: 3 × (B·S), the sampled centres.
template <class T>
class SampleAndGroup {
 public:
  SampleAndGroup(Index npoint, Index nsample) : npoint_(npoint), nsample_(nsample) {}

  // The reference path: materializes the grouped features.
  const Mat<T>& forward(const Mat<T>& xyz, const Mat<T>& feats, Index batch);
  // dgrouped: 2D × (B·S·K) → dfeats: D × (B·N).
  const Mat<T>& backward(const Mat<T>& dgrouped);

  // Only the sampling and the neighbour search (FusedLocalOp consumes the indices).
  // The samples of the batch are independent: with a pool they are searched in parallel.
  void sample(const Mat<T>& xyz, Index batch, ThreadPool* pool = nullptr);
  const IndexVec& centres() const { return centre_; }        // B·S input columns
  const IndexVec& neighbours() const { return neighbour_; }  // B·S·K input columns

  const Mat<T>& new_xyz() const { return new_xyz_; }
  Index npoint() const { return npoint_; }
  Index nsample() const { return nsample_; }

 private:
  Index npoint_, nsample_;
  Index in_cols_ = 0;
  IndexVec centre_;     // B·S: column of each centre in the input
  IndexVec neighbour_;  // B·S·K: column of each group member in the input
  std::vector<SearchScratch<T>> search_;  // one per pool thread
  Mat<T> new_xyz_, grouped_, dfeats_;
};

}  // namespace autorig::nn
