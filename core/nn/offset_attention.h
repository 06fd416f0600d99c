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
// Neither Â nor A is ever kept whole: x_r = (v · A) · diag(1/s), computed by blocks of
// kQueryBlock queries (energy, softmax numerators, x_r += v_I · A_I while the block is in
// cache), the blocks split over the pool in lanes fixed by the sizes.  The backward pass
// rebuilds each block's A_I from q and k the same way (a depth-C/4 product) instead of keeping
// B maps of N × N floats between the passes (256 MiB for pct-baseline at batch 16).  A block is
// query-major (queries × keys), so the softmax over keys runs down columns, vectorized across
// the queries, and the products read it in place.
//
// Inference of a batch (one lane per sample) runs by sample: each thread takes whole samples
// through the layer (h, q/k/v, the attention, trans_conv with its BN folded, the residual) on
// its own scratch, so no C × (B·N) intermediate goes through memory between the steps and the
// pool joins once.  A single sample (two lanes) runs by column slab: h and q/k/v, then the
// lanes, then x_r, h − x_r and trans_conv, three joins instead of five.  The operations are
// those of the batched path, which a backward after either reruns (its caches are batched).
#pragma once

#include "core/nn/conv_bn_act.h"
#include "core/nn/dense.h"

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace autorig::nn {

template <class T>
class OffsetAttention {
 public:
  static constexpr double kColumnEps = 1e-9;
  static constexpr Index kQueryBlock = 128;  // queries per block

  OffsetAttention(ParamStore<T>& store, const std::string& name, Index channels);

  const Mat<T>& forward(const Mat<T>& x, const Mat<T>& xyz, Index batch, Mode mode);
  // The same, with the output written into `out` (C × (B·N): e.g. rows of the concatenation
  // that follows the layers) instead of the layer's own buffer.
  void forward_into(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz, Index batch, Mode mode,
                    Eigen::Ref<Mat<T>> out);
  // dy: C × (B·N) → dx: C × (B·N).  (xyz is data: no gradient.)
  const Mat<T>& backward(const Mat<T>& dy);
  // x_r = v · Â of the last forward, C × (B·N) (the same in both modes: before the BN).
  // Inference by sample or slab keeps none: it is then recomputed.
  const Mat<T>& attention_output();

 private:
  Index query_blocks() const { return (n_ + kQueryBlock - 1) / kQueryBlock; }
  int lanes_per_sample() const;
  // fn(unit, scratch) for every unit (a lane of one sample's query blocks), spread over the
  // pool's threads, each thread with its own scratch.
  template <class Fn>
  void for_units(int units, Fn&& fn);
  const Mat<T>& h() const { return xyz_proj_.output(); }  // x + xyz_proj(xyz), C × (B·N)
  void stack_qkv_weights();                // w_qkv_, b_qkv_ from the three convs
  void forward_batched(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz, Mode mode, Eigen::Ref<Mat<T>> out);
  void infer_by_sample(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz, Eigen::Ref<Mat<T>> out);
  void infer_by_slabs(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz, Eigen::Ref<Mat<T>> out);
  void restore_batched();                  // the batched caches after an inference by sample or slab
  // The steps of both on columns [c0, c0 + w), on the calling thread: h (C × w) and
  // [q; k; v]; then out = h + ReLU(BN(trans_conv(diff))) from diff = h − x_r (C × w).
  void project_columns(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz, Index c0, Index w, T* h, T* qkv);
  void trans_columns(const typename ConvBnAct<T>::Folded& trans, const T* diff, const T* h, Index w, T* out,
                     Index ld_out);
  struct Scratch;
  // Blocks [first, end) of one sample's queries: out (C × N) = Σ_I v_I · A_I and colsum (N)
  // = Σ_I Σ_{i∈I} A(i,j), both overwritten.  q, k: C/4 × N, v: C × N.
  void attend_blocks(const Eigen::Ref<const Mat<T>>& q, const Eigen::Ref<const Mat<T>>& k,
                     const Eigen::Ref<const Mat<T>>& v, Index first, Index end, Eigen::Ref<Mat<T>> out,
                     Eigen::Ref<Vec<T>> colsum, Scratch& sc);
  void attend_units();                     // lane_acc_ or xr_ (v · A), colsum_ from qkv_
  void normalize(Index c0, Index w, const Mat<T>& h);  // xr_, diff_ on columns [c0, c0 + w)
  void attend_backward(const Mat<T>& dd);  // dqkv_; dd = d(h − x_r)

  // Scratch of one thread.
  struct Scratch {
    Mat<T> block;             // kQueryBlock × N: energies, then softmax numerators e
    Mat<T> grad;              // kQueryBlock × N: backward, dA then dE
    Mat<T> scaled;            // C × kQueryBlock: v_I · diag(1/Σ)
    Vec<T> row_max, inv_sum;  // w
    Mat<T> h, qkv, diff;      // inference by sample: h, [q; k; v], x_r then h − x_r (· × N)
  };

  ParamStore<T>* store_;
  Dense<T> xyz_proj_;
  Dense<T> q_conv_, k_conv_, v_conv_;  // their parameters, applied as one stacked product
  ConvBnAct<T> trans_;  // ReLU(BN(trans_conv(·))): "trans_conv" and "after_norm"
  Index batch_ = 0, n_ = 0;
  bool batched_stale_ = false;  // the last forward ran by sample or slab: no batched caches
  std::optional<Eigen::Map<const Mat<T>, 0, Eigen::OuterStride<>>> x_in_;  // its input, for a
  const Mat<T>* xyz_in_ = nullptr;                                         // recomputation
  Mat<T> recomputed_;
  Mat<T> h_slabs_;          // h of an inference by slab, C × (B·N)
  Mat<T> w_qkv_;              // (C/4 + C/4 + C) × C: [Wq; Wk; Wv], copied at every forward
  Vec<T> b_qkv_;              // C/4 + C/4 + C: [0; 0; bv]
  Mat<T> qkv_;                // (C/4 + C/4 + C) × (B·N): [q; k; v]
  Mat<T> colsum_;             // N × B: 1e-9 + Σᵢ A(i,j)
  Mat<T> partial_;            // N × (B·lanes): per-lane partial sums over queries
  std::vector<Scratch> scratch_;
  std::vector<Mat<T>> lane_acc_;  // with more than one lane per sample: each lane's Σ v_I · A_I
                                  // (C × N), then in backward its Σ q_I · dE_I (C/4 × N)
  Mat<T> xr_, diff_, y_;      // C × (B·N)
  // backward scratch
  Mat<T> dh_;
  Mat<T> dqkv_;               // (C/4 + C/4 + C) × (B·N): [dq; dk; dv]
  Mat<T> dw_qkv_;             // (C/4 + C/4 + C) × C
  Mat<T> scaled_;             // C × (B·N): d x_r · diag(1/s)
  Vec<T> t_;                  // B·N: column j of scaled_ · column j of x_r
};

// A chain of SA layers whose outputs are concatenated (Point_Transformer_Last, the PCT
// baseline's encoder):  x_i = sa_i(x_{i−1}, xyz),  out = [x_1; …; x_L]  (L·C × (B·N)).
// Each layer writes into its rows of out, where the next one reads it.
template <class T, std::size_t L>
void forward_chain(std::array<std::unique_ptr<OffsetAttention<T>>, L>& sa, const Mat<T>& x0,
                   const Mat<T>& xyz, Index batch, Mode mode, Mat<T>& out) {
  const Index c = x0.rows();
  out.resize(static_cast<Index>(L) * c, x0.cols());
  sa[0]->forward_into(x0, xyz, batch, mode, out.topRows(c));
  for (std::size_t i = 1; i < L; ++i)
    sa[i]->forward_into(out.middleRows(Index(i - 1) * c, c), xyz, batch, mode,
                        out.middleRows(Index(i) * c, c));
}

// dout: d[x_1; …; x_L] → d x_0 (sa_0's buffer).  x_i feeds both the concatenation and
// sa_{i+1}: its gradient is the sum of the two.  dx: C × (B·N) of scratch.
template <class T, std::size_t L>
const Mat<T>& backward_chain(std::array<std::unique_ptr<OffsetAttention<T>>, L>& sa,
                             const Mat<T>& dout, Mat<T>& dx) {
  const Index c = dout.rows() / static_cast<Index>(L);
  dx = dout.bottomRows(c);
  for (std::size_t i = L - 1; i >= 1; --i)
    dx = sa[i]->backward(dx) + dout.middleRows(Index(i - 1) * c, c);
  return sa[0]->backward(dx);
}

}  // namespace autorig::nn
