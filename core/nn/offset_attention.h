// The organizers' offset-attention layer SA_Layer(C) (docs/models.md):
//   h      = x + xyz_proj(xyz)                  C × N per sample
//   q, k   = q_conv(h), k_conv(h)               C/4 × N (no bias);  v = v_conv(h)  C × N
//   A      = softmax over j of qᵢ·kⱼ            N × N   (row i: query i)
//   Â(i,j) = A(i,j) / (1e-9 + Σᵢ' A(i',j))      column renormalization
//   x_r    = v · Â                              C × N
//   out    = h + ReLU(BN(trans_conv(h − x_r)))
// Batched input x: C × (B·N), xyz: 3 × (B·N); attention runs per sample, the convs and BN
// over all B·N columns.
//
// Â is never formed: x_r = (v · A) · diag(1/s), so the N × N map gets one softmax sweep per
// sample (column by column, in cache, the column sums s accumulated on the way) instead of
// three more passes over N² values; the sweeps are split over the pool by columns.
// Inference keeps no map at all: blocks of kQueryBlock queries at a time, energy, softmax and
// x_r += v_I · A_I while the block is in cache, split over the pool by blocks.  A block is
// kept query-major (queries × keys), so the softmax over keys runs down columns, vectorized
// across the queries, and v_I · A_I reads A_I in place.
#pragma once

#include "core/nn/conv_bn_act.h"
#include "core/nn/dense.h"

#include <string>
#include <vector>

namespace autorig::nn {

template <class T>
class OffsetAttention {
 public:
  static constexpr double kColumnEps = 1e-9;
  static constexpr Index kQueryBlock = 128;  // inference: queries per streamed block

  OffsetAttention(ParamStore<T>& store, const std::string& name, Index channels);

  const Mat<T>& forward(const Mat<T>& x, const Mat<T>& xyz, Index batch, Mode mode);
  // dy: C × (B·N) → dx: C × (B·N).  (xyz is data: no gradient.)
  const Mat<T>& backward(const Mat<T>& dy);
  // x_r = v · Â of the last forward, C × (B·N) (the same in both modes: before the BN).
  const Mat<T>& attention_output() const { return xr_; }

 private:
  void store_maps();            // attn_ and colsum_ of every sample from q and k
  void stream_sample(Index b);  // inference: xr_ of sample b without a map

  ParamStore<T>* store_;
  Dense<T> xyz_proj_, q_conv_, k_conv_, v_conv_;
  ConvBnAct<T> trans_;  // ReLU(BN(trans_conv(·))): "trans_conv" and "after_norm"
  Index batch_ = 0, n_ = 0;
  Mat<T> h_;                  // C × (B·N)
  std::vector<Mat<T>> attn_;  // B of N × N: Aᵀ (row: key j, column: query i), before the renormalization
  Mat<T> colsum_;             // N × B: 1e-9 + Σᵢ A(i,j)
  bool maps_stored_ = false;  // attn_ / colsum_ belong to the last forward
  Mat<T> partial_;            // N × lanes: per-lane partial sums over columns
  std::vector<Mat<T>> lane_energy_, lane_xr_;  // inference, per lane: kQueryBlock × N, C × N
  std::vector<Vec<T>> lane_stats_;             // inference, 2 per lane: row max, row 1/sum
  Mat<T> xr_, diff_, y_;      // C × (B·N)
  // backward scratch
  Mat<T> dh_, dq_, dk_, dv_;
  Mat<T> d_attn_;             // N × N
  Mat<T> scaled_;             // C × N: a gradient with column j divided by s_j
  Vec<T> dot_;                // N
};

}  // namespace autorig::nn
