#include "core/nn/offset_attention.h"

#include "core/nn/activation.h"
#include "core/nn/exp2_shifted.h"
#include "core/nn/gemm.h"
#include "core/nn/thread_pool.h"

#include <algorithm>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace autorig::nn {

template <class T>
OffsetAttention<T>::OffsetAttention(ParamStore<T>& store, const std::string& name, Index channels)
    : store_(&store),
      xyz_proj_(store, name + ".xyz_proj", 3, channels, false),
      q_conv_(store, name + ".q_conv", channels, channels / 4, false),
      k_conv_(store, name + ".k_conv", channels, channels / 4, false),
      v_conv_(store, name + ".v_conv", channels, channels, true),
      trans_(store, name + ".trans_conv", name + ".after_norm", channels, channels, true,
             Activation::kReLU) {
  if (channels < 4 || channels % 4 != 0)
    throw std::invalid_argument("SA_Layer: channels must be a positive multiple of 4");
}

namespace {

template <class T>
using RowVec = Eigen::Matrix<T, 1, Eigen::Dynamic>;

// A sample gets kLaneTarget / batch lanes of query blocks (at least 1, at most kMaxLanes), so
// a single sample still keeps two threads busy while a batch runs one lane per sample, with
// no partial accumulators to add up.  The lanes depend on the sizes alone, so no result
// depends on the number of threads.
constexpr Index kMaxLanes = 8;
constexpr Index kLaneTarget = 2;

// fn(task) for every task, on the pool when there is one.
template <class Fn>
void for_tasks(ThreadPool* pool, int tasks, Fn&& fn) {
  if (pool == nullptr) {
    for (int t = 0; t < tasks; ++t) fn(t);
  } else {
    pool->run(tasks, fn);
  }
}

// e = log2(e)·q_Iᵀ k (w × N: the energies of queries I in base 2, in place), then the
// softmax numerators of each row, e = 2^(e − row max) = exp(energy − its row max), with
// inv_sum = 1 / Σ_j e (w values).  The row maxima come from the product's finish (no pass of
// their own); the division by the row sums is left to the callers, who fold diag(inv_sum)
// into an operand w times smaller than e.  e is column-major, so the exp pass runs down
// whole columns, vectorized across the queries.
template <class T, class Q, class K, class E>
void block_softmax_numerators(const Q& q_i, const K& k, E&& e, Vec<T>& row_max, Vec<T>& inv_sum) {
  row_max.setConstant(q_i.cols(), -std::numeric_limits<T>::infinity());
  matmul(nullptr, Op::kT, q_i, Op::kN, k, e, std::numbers::log2e_v<T>, T(0),
         RowShiftAct<T>{nullptr, Activation::kNone, row_max.data()});
  inv_sum.setZero(e.rows());
  for (Index j = 0; j < e.cols(); ++j) exp2_shifted_accumulate(&e(0, j), row_max.data(), inv_sum.data(), e.rows());
  inv_sum = inv_sum.cwiseInverse();
}

// x_r = (v · A) · diag(1/s) in place, then diff = h − x_r (C × w each; diff may be xr itself):
// the one way both the batched pass and the by-sample path finish the attention.
template <class Xr, class S, class H, class D>
void divide_and_subtract(Xr&& xr, const S& s, const H& h, D&& diff) {
  xr.array().rowwise() /= s.array();
  diff = h - xr;
}

// fn(first column, width) over parts of `cols` columns of `rows` values, on the pool
// (elementwise passes).
template <class Fn>
void for_columns(ThreadPool* pool, Index cols, Index rows, Fn&& fn) {
  for_ranges(pool, cols, rows, [&](std::int64_t c0, std::int64_t c1) { fn(Index(c0), Index(c1 - c0)); });
}

template <class T, class Fn>
void for_columns(ThreadPool* pool, const Mat<T>& x, Fn&& fn) {
  for_columns(pool, x.cols(), x.rows(), fn);
}

// dst(:, b·n + j) = Σ_l acc[b·lanes + l](:, j), the lanes added in lane order, for each of the
// batch samples (dst: rows × (batch·n)).
template <class T, class Dst>
void add_lanes(ThreadPool* pool, const std::vector<Mat<T>>& acc, int lanes, Index batch, Index n, Dst&& dst) {
  for (Index b = 0; b < batch; ++b)
    for_columns(pool, n, dst.rows(), [&](Index c0, Index w) {
      auto out = dst.middleCols(b * n + c0, w);
      out = acc[static_cast<std::size_t>(b * lanes)].middleCols(c0, w);
      for (int l = 1; l < lanes; ++l) out += acc[static_cast<std::size_t>(b * lanes + l)].middleCols(c0, w);
    });
}

}  // namespace

template <class T>
int OffsetAttention<T>::lanes_per_sample() const {
  return static_cast<int>(std::clamp<Index>(kLaneTarget / batch_, 1, std::min(query_blocks(), kMaxLanes)));
}

template <class T>
template <class Fn>
void OffsetAttention<T>::for_units(int units, Fn&& fn) {
  ThreadPool* pool = store_->pool();
  const int threads = pool == nullptr ? 1 : std::min(pool->threads(), units);
  if (scratch_.size() < static_cast<std::size_t>(threads)) scratch_.resize(static_cast<std::size_t>(threads));
  for_tasks(pool, threads, [&](int t) {
    Scratch& sc = scratch_[static_cast<std::size_t>(t)];
    for (int u = t; u < units; u += threads) fn(u, sc);
  });
}

template <class T>
void OffsetAttention<T>::attend_blocks(const Eigen::Ref<const Mat<T>>& q, const Eigen::Ref<const Mat<T>>& k,
                                       const Eigen::Ref<const Mat<T>>& v, Index first, Index end,
                                       Eigen::Ref<Mat<T>> out, Eigen::Ref<Vec<T>> colsum, Scratch& sc) {
  colsum.setZero();
  sc.block.resize(kQueryBlock, n_);
  sc.scaled.resize(v.rows(), kQueryBlock);
  for (Index blk = first; blk < end; ++blk) {
    const Index i0 = blk * kQueryBlock, w = std::min(kQueryBlock, n_ - i0);
    auto e = sc.block.topRows(w);                                   // w × N: queries × keys
    block_softmax_numerators<T>(q.middleCols(i0, w), k, e, sc.row_max, sc.inv_sum);  // A_I = diag(inv_sum) · e
    auto vs = sc.scaled.leftCols(w);
    vs.noalias() = v.middleCols(i0, w) * sc.inv_sum.asDiagonal();  // C × w
    const T beta = blk == first ? T(0) : T(1);
    matmul(nullptr, Op::kN, vs, Op::kN, e, out, T(1), beta);  // += v_I · A_I  (C × N)
    colsum.noalias() += e.transpose() * sc.inv_sum;           // += Σ_{i∈I} A(i,j)
  }
}

template <class T>
void OffsetAttention<T>::attend_units() {
  const Index c4 = q_conv_.out(), c = v_conv_.out(), blocks = query_blocks();
  const auto q = qkv_.topRows(c4);          // C/4 × (B·N)
  const auto k = qkv_.middleRows(c4, c4);  // C/4 × (B·N)
  const auto v = qkv_.bottomRows(c);       // C × (B·N)
  const int lanes = lanes_per_sample(), units = static_cast<int>(batch_) * lanes;
  partial_.resize(n_, units);
  lane_acc_.resize(lanes > 1 ? static_cast<std::size_t>(units) : 0);
  for (Mat<T>& acc : lane_acc_) acc.resize(c, n_);
  for_units(units, [&](int u, Scratch& sc) {
    const Index b = u / lanes, lane = u % lanes;
    Eigen::Ref<Mat<T>> out = lanes > 1 ? Eigen::Ref<Mat<T>>(lane_acc_[static_cast<std::size_t>(u)])
                                       : Eigen::Ref<Mat<T>>(xr_.middleCols(b * n_, n_));  // C × N
    attend_blocks(q.middleCols(b * n_, n_), k.middleCols(b * n_, n_), v.middleCols(b * n_, n_),
                  blocks * lane / lanes, blocks * (lane + 1) / lanes, out, partial_.col(u), sc);
  });
  for (Index b = 0; b < batch_; ++b)
    colsum_.col(b) = partial_.middleCols(b * lanes, lanes).rowwise().sum().array() + T(kColumnEps);
}

template <class T>
void OffsetAttention<T>::normalize(Index c0, Index w, const Mat<T>& h) {
  // x_r = (v · A) · diag(1/s) = v · Â (v · A: the lanes' sum, in lane order), and h − x_r, in
  // one pass.  colsum_ (N × B) is s of column b·N + j.
  const int lanes = lanes_per_sample();
  for (Index j0 = c0; j0 < c0 + w;) {  // the part of [c0, c0 + w) in sample b
    const Index b = j0 / n_, len = std::min(c0 + w, (b + 1) * n_) - j0;
    auto xr = xr_.middleCols(j0, len);
    if (lanes > 1) {
      const auto acc = [&](int l) {
        return lane_acc_[static_cast<std::size_t>(b * lanes + l)].middleCols(j0 - b * n_, len);
      };
      xr = acc(0);
      for (int l = 1; l < lanes; ++l) xr += acc(l);
    }
    divide_and_subtract(xr, Eigen::Map<const RowVec<T>>(colsum_.data() + j0, len), h.middleCols(j0, len),
                        diff_.middleCols(j0, len));
    j0 += len;
  }
}

template <class T>
void OffsetAttention<T>::attend_backward(const Mat<T>& dd) {
  const Index c4 = q_conv_.out(), c = v_conv_.out(), blocks = query_blocks();
  const auto q = qkv_.topRows(c4);          // C/4 × (B·N)
  const auto k = qkv_.middleRows(c4, c4);  // C/4 × (B·N)
  const auto v = qkv_.bottomRows(c);       // C × (B·N)
  dqkv_.resize(qkv_.rows(), qkv_.cols());
  auto dq_all = dqkv_.topRows(c4), dk_all = dqkv_.middleRows(c4, c4), dv_all = dqkv_.bottomRows(c);
  ThreadPool* pool = store_->pool();
  // g = d x_r = −dd.  Through x_r = v · A · diag(1/s), with s_j = ε + Σ_i A(i,j):
  //   G = g · diag(1/s)  (C × N),   t_j = G(:,j) · x_r(:,j),
  //   dv = G · Aᵀ,   dA(i,j) = (vᵀ · G)(i,j) − t_j.
  scaled_.resize(c, dd.cols());
  t_.resize(dd.cols());
  for_columns(pool, dd, [&](Index c0, Index w) {
    scaled_.middleCols(c0, w) =
        -(dd.middleCols(c0, w).array().rowwise() / Eigen::Map<const RowVec<T>>(colsum_.data() + c0, w).array());
    for (Index j = c0; j < c0 + w; ++j) t_(j) = scaled_.col(j).dot(xr_.col(j));
  });
  // Every block of queries I rebuilds A_I from q and k (a depth-C/4 product) instead of
  // keeping B maps of N × N from the forward pass; then, with A_I = diag(1/Σ) · e:
  //   dv_I = (G · eᵀ) · diag(1/Σ);   dA_I = v_Iᵀ · G − tᵀ;
  //   dE(i,j) = A(i,j)·(dA(i,j) − ρ_i),  ρ_i = Σ_j A(i,j)·dA(i,j)  (the softmax of row i);
  //   dq_I = k · dE_Iᵀ;   dk += q_I · dE_I  (summed over the lanes in lane order).
  const int lanes = lanes_per_sample(), units = static_cast<int>(batch_) * lanes;
  lane_acc_.resize(lanes > 1 ? static_cast<std::size_t>(units) : 0);
  for (Mat<T>& acc : lane_acc_) acc.resize(c4, n_);
  for_units(units, [&](int u, Scratch& sc) {
    const Index b = u / lanes, lane = u % lanes;
    const auto qb = q.middleCols(b * n_, n_), kb = k.middleCols(b * n_, n_), vb = v.middleCols(b * n_, n_);
    const auto g = scaled_.middleCols(b * n_, n_);
    const auto t = t_.segment(b * n_, n_);
    Eigen::Ref<Mat<T>> dk = lanes > 1 ? Eigen::Ref<Mat<T>>(lane_acc_[static_cast<std::size_t>(u)])
                                      : Eigen::Ref<Mat<T>>(dk_all.middleCols(b * n_, n_));  // C/4 × N
    sc.block.resize(kQueryBlock, n_);
    sc.grad.resize(kQueryBlock, n_);
    const Index first_block = blocks * lane / lanes;
    for (Index blk = first_block; blk < blocks * (lane + 1) / lanes; ++blk) {
      const Index i0 = blk * kQueryBlock, w = std::min(kQueryBlock, n_ - i0);
      auto e = sc.block.topRows(w);  // w × N
      block_softmax_numerators<T>(qb.middleCols(i0, w), kb, e, sc.row_max, sc.inv_sum);
      auto dv = dv_all.middleCols(b * n_ + i0, w);
      matmul(nullptr, Op::kN, g, Op::kT, e, dv);  // C × w
      dv.array().rowwise() *= sc.inv_sum.transpose().array();
      auto d = sc.grad.topRows(w);                                     // w × N
      matmul(nullptr, Op::kT, vb.middleCols(i0, w), Op::kN, g, d);  // v_Iᵀ · G
      Vec<T>& rho = sc.row_max;  // the row maxima are spent
      rho.setZero(w);
      for (Index j = 0; j < n_; ++j) {
        auto dj = d.col(j);
        dj.array() -= t(j);  // dA
        rho += dj.cwiseProduct(e.col(j));
      }
      rho = rho.cwiseProduct(sc.inv_sum);
      for (Index j = 0; j < n_; ++j) {
        auto dj = d.col(j);
        dj = (dj - rho).cwiseProduct(e.col(j)).cwiseProduct(sc.inv_sum);  // dE
      }
      auto dq = dq_all.middleCols(b * n_ + i0, w);
      matmul(nullptr, Op::kN, kb, Op::kT, d, dq);  // C/4 × w
      const T beta = blk == first_block ? T(0) : T(1);
      matmul(nullptr, Op::kN, qb.middleCols(i0, w), Op::kN, d, dk, T(1), beta);  // C/4 × N
    }
  });
  if (lanes > 1) add_lanes(pool, lane_acc_, lanes, batch_, n_, dk_all);
}

template <class T>
const Mat<T>& OffsetAttention<T>::forward(const Mat<T>& x, const Mat<T>& xyz, Index batch,
                                          Mode mode) {
  y_.resize(x.rows(), x.cols());
  forward_into(x, xyz, batch, mode, y_);
  return y_;
}

template <class T>
void OffsetAttention<T>::stack_qkv_weights() {
  // [q; k; v] = [Wq; Wk; Wv] · h + [0; 0; bv]
  const Index c = v_conv_.in(), c4 = q_conv_.out();
  w_qkv_.resize(2 * c4 + c, c);
  w_qkv_.topRows(c4) = q_conv_.weight();
  w_qkv_.middleRows(c4, c4) = k_conv_.weight();
  w_qkv_.bottomRows(c) = v_conv_.weight();
  b_qkv_.setZero(2 * c4 + c);
  b_qkv_.tail(c) = v_conv_.bias().col(0);
}

template <class T>
void OffsetAttention<T>::forward_into(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz,
                                      Index batch, Mode mode, Eigen::Ref<Mat<T>> out) {
  if (batch <= 0 || x.cols() % batch != 0 || xyz.rows() != 3 || xyz.cols() != x.cols() ||
      out.rows() != x.rows() || out.cols() != x.cols())
    throw std::invalid_argument("SA_Layer: inconsistent batch/point counts");
  if (x.rows() != v_conv_.in())
    throw std::invalid_argument("SA_Layer: input has " + std::to_string(x.rows()) +
                                " channels, expected " + std::to_string(v_conv_.in()));
  batch_ = batch;
  n_ = x.cols() / batch;
  x_in_.emplace(x.data(), x.rows(), x.cols(), Eigen::OuterStride<>(x.outerStride()));
  xyz_in_ = &xyz;
  stack_qkv_weights();
  batched_stale_ = mode == Mode::kInfer;
  if (!batched_stale_) {
    forward_batched(x, xyz, mode, out);
  } else if (lanes_per_sample() == 1) {
    infer_by_sample(x, xyz, out);
  } else {
    infer_by_slabs(x, xyz, out);
  }
}

template <class T>
void OffsetAttention<T>::forward_batched(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz, Mode mode,
                                         Eigen::Ref<Mat<T>> out) {
  const Mat<T>& h = xyz_proj_.forward(xyz, x);  // x + xyz_proj(xyz), the sum in the product's finish
  matmul(store_->pool(), Op::kN, w_qkv_, Op::kN, h, qkv_, T(1), T(0), RowShiftAct<T>{b_qkv_.data()});
  colsum_.resize(n_, batch_);
  xr_.resize(h.rows(), h.cols());
  diff_.resize(h.rows(), h.cols());
  attend_units();
  for_columns(store_->pool(), xr_, [&](Index c0, Index w) { normalize(c0, w, h); });
  trans_.forward_residual(diff_, h, mode, out);  // h + ReLU(BN(trans_conv(h − x_r)))
}

template <class T>
void OffsetAttention<T>::project_columns(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz, Index c0,
                                         Index w, T* h, T* qkv) {
  // h = x + xyz_proj(xyz) (C × w) and [q; k; v] = [Wq; Wk; Wv] · h + [0; 0; bv], on the
  // calling thread
  const Index c = x.rows(), rows_qkv = w_qkv_.rows();
  const auto w_pos = xyz_proj_.weight();  // C × 3
  gemm(nullptr, Op::kN, Op::kN, c, w, 3, T(1), w_pos.data(), w_pos.outerStride(),
       xyz.data() + c0 * xyz.outerStride(), xyz.outerStride(), T(0), h, c,
       RowShiftAct<T>{.add = x.data() + c0 * x.outerStride(), .add_ld = x.outerStride()});
  gemm(nullptr, Op::kN, Op::kN, rows_qkv, w, c, T(1), w_qkv_.data(), rows_qkv, h, c, T(0), qkv, rows_qkv,
       RowShiftAct<T>{b_qkv_.data()});
}

template <class T>
void OffsetAttention<T>::trans_columns(const typename ConvBnAct<T>::Folded& trans, const T* diff, const T* h,
                                       Index w, T* out, Index ld_out) {
  // out = h + ReLU(BN(trans_conv(h − x_r))) on w columns (diff = h − x_r, h: C × w), on the
  // calling thread
  const Index c = trans.weight.rows();
  gemm(nullptr, Op::kN, Op::kN, c, w, c, T(1), trans.weight.data(), trans.weight.outerStride(), diff, c, T(0),
       out, ld_out,
       RowShiftAct<T>{.shift = trans.shift.data(), .act = trans.act, .add = h, .add_ld = c,
                      .scale = trans.scale.data()});
}

template <class T>
void OffsetAttention<T>::infer_by_slabs(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz,
                                        Eigen::Ref<Mat<T>> out) {
  const Index c = x.rows(), cols = x.cols(), rows_qkv = w_qkv_.rows();
  ThreadPool* pool = store_->pool();
  h_slabs_.resize(c, cols);
  qkv_.resize(rows_qkv, cols);
  colsum_.resize(n_, batch_);
  xr_.resize(c, cols);
  diff_.resize(c, cols);
  for_columns(pool, cols, rows_qkv * c, [&](Index c0, Index w) {
    project_columns(x, xyz, c0, w, h_slabs_.data() + c0 * c, qkv_.data() + c0 * rows_qkv);
  });
  attend_units();
  const auto trans = trans_.folded_inference();
  for_columns(pool, cols, c * c, [&](Index c0, Index w) {
    normalize(c0, w, h_slabs_);  // x_r and h − x_r
    trans_columns(trans, diff_.data() + c0 * c, h_slabs_.data() + c0 * c, w, out.data() + c0 * out.outerStride(),
                  out.outerStride());
  });
}

template <class T>
void OffsetAttention<T>::infer_by_sample(const Eigen::Ref<const Mat<T>>& x, const Mat<T>& xyz,
                                         Eigen::Ref<Mat<T>> out) {
  const Index c = x.rows(), c4 = q_conv_.out(), blocks = query_blocks();
  const auto trans = trans_.folded_inference();
  partial_.resize(n_, batch_);
  for_units(static_cast<int>(batch_), [&](int b, Scratch& sc) {
    const Index col0 = b * n_;
    sc.h.resize(c, n_);
    sc.qkv.resize(w_qkv_.rows(), n_);
    sc.diff.resize(c, n_);
    project_columns(x, xyz, col0, n_, sc.h.data(), sc.qkv.data());
    auto colsum = partial_.col(b);
    attend_blocks(sc.qkv.topRows(c4), sc.qkv.middleRows(c4, c4), sc.qkv.bottomRows(c), 0, blocks, sc.diff,
                  colsum, sc);
    colsum.array() += T(kColumnEps);
    divide_and_subtract(sc.diff, colsum.transpose(), sc.h, sc.diff);  // h − x_r, in place
    trans_columns(trans, sc.diff.data(), sc.h.data(), n_, out.data() + col0 * out.outerStride(),
                  out.outerStride());
  });
}

template <class T>
void OffsetAttention<T>::restore_batched() {
  if (!batched_stale_) return;
  recomputed_.resize(x_in_->rows(), x_in_->cols());
  forward_batched(*x_in_, *xyz_in_, Mode::kInfer, recomputed_);
  batched_stale_ = false;
}

template <class T>
const Mat<T>& OffsetAttention<T>::attention_output() {
  restore_batched();
  return xr_;
}

template <class T>
const Mat<T>& OffsetAttention<T>::backward(const Mat<T>& dy) {
  restore_batched();
  ThreadPool* pool = store_->pool();
  const Mat<T>& dd = trans_.backward(dy);  // d(h − x_r)
  dh_.resize(dy.rows(), dy.cols());
  for_columns(pool, dy, [&](Index c0, Index w) {
    dh_.middleCols(c0, w) = dy.middleCols(c0, w) + dd.middleCols(c0, w);
  });
  attend_backward(dd);
  // The three projections' gradients in one product each:
  //   d[Wq; Wk; Wv] = [dq; dk; dv] · hᵀ,   dh += [Wq; Wk; Wv]ᵀ · [dq; dk; dv].
  const Index c = dy.rows(), c4 = q_conv_.out();
  matmul(pool, Op::kN, dqkv_, Op::kT, h(), dw_qkv_);
  q_conv_.weight_grad() += dw_qkv_.topRows(c4);
  k_conv_.weight_grad() += dw_qkv_.middleRows(c4, c4);
  v_conv_.weight_grad() += dw_qkv_.bottomRows(c);
  v_conv_.bias_grad().col(0) += dqkv_.bottomRows(c).rowwise().sum();
  matmul(pool, Op::kT, w_qkv_, Op::kN, dqkv_, dh_, T(1), T(1));
  xyz_proj_.backward(dh_, /*want_dx=*/false);
  return dh_;
}

template class OffsetAttention<float>;
template class OffsetAttention<double>;

}  // namespace autorig::nn
