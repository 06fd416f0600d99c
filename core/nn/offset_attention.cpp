#include "core/nn/offset_attention.h"

#include "core/nn/activation.h"
#include "core/nn/gemm.h"
#include "core/nn/thread_pool.h"

#include <algorithm>
#include <stdexcept>
#include <utility>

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

// The sums over columns are split into lanes fixed by the sizes alone, each with its own
// partial sum, added in lane order: the result is the same for any number of threads.
constexpr Index kMaxLanes = 8;

// Columns [c0, c1) of lane t of `lanes` over n columns.
std::pair<Index, Index> lane_columns(int t, int lanes, Index n) {
  return {n * t / lanes, n * (t + 1) / lanes};
}

int column_lanes(Index n) { return static_cast<int>(std::clamp<Index>(n / 64, 1, kMaxLanes)); }

// fn(lane) for every lane, on the pool when there is one.
template <class Fn>
void for_lanes(ThreadPool* pool, int lanes, Fn&& fn) {
  if (pool == nullptr) {
    for (int t = 0; t < lanes; ++t) fn(t);
  } else {
    pool->run(lanes, fn);
  }
}

// Softmax of each column of e (in place) with the sum of the columns added to `colsum`.
template <class T, class E, class S>
void softmax_columns_accumulate(E&& e, Index c0, Index c1, S&& colsum) {
  for (Index i = c0; i < c1; ++i) {
    auto col = e.col(i);
    const T m = col.maxCoeff();
    col = (col.array() - m).exp();
    col /= col.sum();
    colsum += col;
  }
}

// Softmax of each row of e (w queries × N keys, in place), with the sums of its columns
// (over these queries) added to `colsum`.  e is column-major, so every pass runs down
// whole columns: vectorized across the queries.  row_max, row_sum: w values of scratch.
template <class T, class E, class S>
void softmax_rows_accumulate(E&& e, S&& colsum, Vec<T>& row_max, Vec<T>& row_sum) {
  const Index n = e.cols();
  row_max = e.col(0);
  for (Index j = 1; j < n; ++j) row_max = row_max.cwiseMax(e.col(j));
  row_sum.setZero(e.rows());
  for (Index j = 0; j < n; ++j) {
    auto col = e.col(j);
    col = (col - row_max).array().exp().matrix();
    row_sum += col;
  }
  row_sum = row_sum.cwiseInverse();
  for (Index j = 0; j < n; ++j) {
    auto col = e.col(j);
    col = col.cwiseProduct(row_sum);
    colsum(j) += col.sum();
  }
}

// fn(first column, width) over parts of x's columns, on the pool (elementwise passes).
template <class T, class Fn>
void for_columns(ThreadPool* pool, const Mat<T>& x, Fn&& fn) {
  for_ranges(pool, x.cols(), x.rows(),
             [&](std::int64_t c0, std::int64_t c1) { fn(Index(c0), Index(c1 - c0)); });
}

}  // namespace

template <class T>
void OffsetAttention<T>::store_maps() {
  const Mat<T>& q = q_conv_.output();
  const Mat<T>& k = k_conv_.output();
  attn_.resize(static_cast<std::size_t>(batch_));
  ThreadPool* pool = store_->pool();
  const int lanes = column_lanes(n_);
  partial_.resize(n_, lanes);
  for (Index b = 0; b < batch_; ++b) {
    // Stored transposed, Aᵀ (key j × query i): the softmax over keys is a sweep down each
    // column, and the sums over queries (s_j) a sum of columns.
    Mat<T>& at = attn_[static_cast<std::size_t>(b)];
    matmul(pool, Op::kT, k.middleCols(b * n_, n_), Op::kN, q.middleCols(b * n_, n_), at);  // energyᵀ
    for_lanes(pool, lanes, [&](int t) {
      const auto [c0, c1] = lane_columns(t, lanes, n_);
      partial_.col(t).setZero();
      softmax_columns_accumulate<T>(at, c0, c1, partial_.col(t));
    });
    colsum_.col(b) = partial_.rowwise().sum().array() + T(kColumnEps);
  }
  maps_stored_ = true;
}

template <class T>
void OffsetAttention<T>::stream_sample(Index b) {
  const auto q = q_conv_.output().middleCols(b * n_, n_);  // C/4 × N
  const auto k = k_conv_.output().middleCols(b * n_, n_);  // C/4 × N
  const auto v = v_conv_.output().middleCols(b * n_, n_);  // C × N
  const Index blocks = (n_ + kQueryBlock - 1) / kQueryBlock;
  ThreadPool* pool = store_->pool();
  const int lanes = static_cast<int>(std::min(blocks, kMaxLanes));
  lane_energy_.resize(static_cast<std::size_t>(lanes));
  lane_xr_.resize(static_cast<std::size_t>(lanes));
  partial_.resize(n_, lanes);
  lane_stats_.resize(static_cast<std::size_t>(2 * lanes));
  for_lanes(pool, lanes, [&](int t) {
    Mat<T>& e = lane_energy_[static_cast<std::size_t>(t)];  // block × N: queries × keys
    Mat<T>& xr = lane_xr_[static_cast<std::size_t>(t)];     // C × N
    e.resize(kQueryBlock, n_);
    xr.resize(v.rows(), n_);
    partial_.col(t).setZero();
    const Index first_block = blocks * t / lanes;
    for (Index blk = first_block; blk < blocks * (t + 1) / lanes; ++blk) {
      const Index i0 = blk * kQueryBlock, w = std::min(kQueryBlock, n_ - i0);
      auto eq = e.topRows(w);
      matmul(nullptr, Op::kT, q.middleCols(i0, w), Op::kN, k, eq);  // energy of these queries
      softmax_rows_accumulate<T>(eq, partial_.col(t), lane_stats_[static_cast<std::size_t>(2 * t)],
                                 lane_stats_[static_cast<std::size_t>(2 * t + 1)]);
      const T beta = blk == first_block ? T(0) : T(1);
      matmul(nullptr, Op::kN, v.middleCols(i0, w), Op::kN, eq, xr, T(1), beta);  // += v_I · A_I
    }
  });
  auto s = colsum_.col(b);
  s = partial_.rowwise().sum().array() + T(kColumnEps);
  // x_r = (Σ lanes) · diag(1/s), and h − x_r, by column ranges (each column the same
  // sums in the same order on any pool).
  const int out_lanes = column_lanes(n_);
  for_lanes(pool, out_lanes, [&](int t) {
    const auto [c0, c1] = lane_columns(t, out_lanes, n_);
    auto xr = xr_.middleCols(b * n_ + c0, c1 - c0);
    xr = lane_xr_[0].middleCols(c0, c1 - c0);
    for (int l = 1; l < lanes; ++l) xr += lane_xr_[static_cast<std::size_t>(l)].middleCols(c0, c1 - c0);
    xr.array().rowwise() /= s.segment(c0, c1 - c0).transpose().array();  // · diag(1/s) = v · Â
    diff_.middleCols(b * n_ + c0, c1 - c0) = h_.middleCols(b * n_ + c0, c1 - c0) - xr;
  });
}

template <class T>
const Mat<T>& OffsetAttention<T>::forward(const Mat<T>& x, const Mat<T>& xyz, Index batch,
                                          Mode mode) {
  if (batch <= 0 || x.cols() % batch != 0 || xyz.cols() != x.cols())
    throw std::invalid_argument("SA_Layer: inconsistent batch/point counts");
  batch_ = batch;
  n_ = x.cols() / batch;
  ThreadPool* pool = store_->pool();
  const Mat<T>& pos = xyz_proj_.forward(xyz);
  h_.resize(x.rows(), x.cols());
  for_columns(pool, x, [&](Index c0, Index w) {
    h_.middleCols(c0, w) = x.middleCols(c0, w) + pos.middleCols(c0, w);
  });
  q_conv_.forward(h_);
  k_conv_.forward(h_);
  const Mat<T>& v = v_conv_.forward(h_);
  colsum_.resize(n_, batch);
  xr_.resize(h_.rows(), h_.cols());
  diff_.resize(h_.rows(), h_.cols());
  if (mode == Mode::kInfer) {
    // No N × N map is kept: a backward after this (frozen-BN training, tests) rebuilds them.
    maps_stored_ = false;
    for (Index b = 0; b < batch; ++b) stream_sample(b);
  } else {
    store_maps();
    for (Index b = 0; b < batch; ++b) {
      auto xr = xr_.middleCols(b * n_, n_);
      matmul(store_->pool(), Op::kN, v.middleCols(b * n_, n_), Op::kT, attn_[static_cast<std::size_t>(b)], xr);  // v · A
      xr.array().rowwise() /= colsum_.col(b).transpose().array();  // · diag(1/s) = v · Â
    }
  }
  if (mode != Mode::kInfer) {  // inference: written by stream_sample
    for_columns(pool, h_, [&](Index c0, Index w) {
      diff_.middleCols(c0, w) = h_.middleCols(c0, w) - xr_.middleCols(c0, w);
    });
  }
  const Mat<T>& r = trans_.forward(diff_, mode);
  y_.resize(h_.rows(), h_.cols());
  for_columns(pool, h_, [&](Index c0, Index w) {
    y_.middleCols(c0, w) = h_.middleCols(c0, w) + r.middleCols(c0, w);
  });
  return y_;
}

template <class T>
const Mat<T>& OffsetAttention<T>::backward(const Mat<T>& dy) {
  if (!maps_stored_) store_maps();
  ThreadPool* pool = store_->pool();
  const Mat<T>& dd = trans_.backward(dy);  // d(h − x_r)
  dh_.resize(dy.rows(), dy.cols());
  for_columns(pool, dy, [&](Index c0, Index w) {
    dh_.middleCols(c0, w) = dy.middleCols(c0, w) + dd.middleCols(c0, w);
  });
  const Mat<T>& q = q_conv_.output();
  const Mat<T>& k = k_conv_.output();
  const Mat<T>& v = v_conv_.output();
  dq_.resize(q.rows(), q.cols());
  dk_.resize(k.rows(), k.cols());
  dv_.resize(v.rows(), v.cols());
  const int lanes = column_lanes(n_);
  partial_.resize(n_, lanes);
  for (Index b = 0; b < batch_; ++b) {
    const Mat<T>& at = attn_[static_cast<std::size_t>(b)];  // Aᵀ
    const auto s = colsum_.col(b);
    const auto dd_b = dd.middleCols(b * n_, n_);  // d x_r = −dd
    // dv = dx_r · Âᵀ = (dx_r · diag(1/s)) · Aᵀ
    scaled_ = dd_b.array().rowwise() / s.transpose().array();
    auto dv = dv_.middleCols(b * n_, n_);
    matmul(pool, Op::kN, scaled_, Op::kN, at, dv, T(-1));
    matmul(pool, Op::kT, dd_b, Op::kN, v.middleCols(b * n_, n_), d_attn_, T(-1));  // dÂᵀ = dx_rᵀ · v
    // Through the renormalization, Â(i,j) = A(i,j) / s_j (row j of the transposes):
    //   dA(i,j) = (dÂ(i,j) − dot_j) / s_j,   dot_j = Σ_k dÂ(k,j)·A(k,j) / s_j,
    // then through the softmax of column i:  dE(j,i) = A(j,i)·(dA(j,i) − Σ_j' dA(j',i)·A(j',i)).
    for_lanes(pool, lanes, [&](int t) {
      const auto [c0, c1] = lane_columns(t, lanes, n_);
      auto part = partial_.col(t);
      part.setZero();
      for (Index i = c0; i < c1; ++i) part += d_attn_.col(i).cwiseProduct(at.col(i));
    });
    dot_ = partial_.rowwise().sum().cwiseQuotient(s);
    for_lanes(pool, lanes, [&](int t) {  // columns are independent here
      const auto [c0, c1] = lane_columns(t, lanes, n_);
      for (Index i = c0; i < c1; ++i) {
        auto g = d_attn_.col(i);
        g = (g - dot_).cwiseQuotient(s);
        const T inner = g.dot(at.col(i));
        g = at.col(i).cwiseProduct((g.array() - inner).matrix());
      }
    });
    auto dq = dq_.middleCols(b * n_, n_);
    auto dk = dk_.middleCols(b * n_, n_);
    matmul(pool, Op::kN, k.middleCols(b * n_, n_), Op::kN, d_attn_, dq);  // dq = k · dEᵀ
    matmul(pool, Op::kN, q.middleCols(b * n_, n_), Op::kT, d_attn_, dk);  // dk = q · dE
  }
  const std::pair<Dense<T>*, const Mat<T>*> convs[] = {{&q_conv_, &dq_}, {&k_conv_, &dk_},
                                                       {&v_conv_, &dv_}};
  for (const auto& [conv, dout] : convs) {
    const Mat<T>& dx = conv->backward(*dout);
    for_columns(pool, dh_, [&](Index c0, Index w) { dh_.middleCols(c0, w) += dx.middleCols(c0, w); });
  }
  xyz_proj_.backward(dh_, /*want_dx=*/false);
  return dh_;
}

template class OffsetAttention<float>;
template class OffsetAttention<double>;

}  // namespace autorig::nn
