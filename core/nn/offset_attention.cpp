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

// Softmax numerators of each row of e (w queries × N keys, in place): e = exp(e − row max),
// and inv_sum = 1 / Σ_j e (w values).  The division by the row sums is left to the callers,
// who fold diag(inv_sum) into an operand w times smaller than e.  e is column-major, so both
// passes run down whole columns, vectorized across the queries.  row_max: w values of scratch.
template <class T, class E>
void softmax_numerators(E&& e, Vec<T>& row_max, Vec<T>& inv_sum) {
  const Index n = e.cols();
  row_max = e.col(0);
  for (Index j = 1; j < n; ++j) row_max = row_max.cwiseMax(e.col(j));
  inv_sum.setZero(e.rows());
  for (Index j = 0; j < n; ++j) {
    auto col = e.col(j);
    col = (col - row_max).array().exp().matrix();
    inv_sum += col;
  }
  inv_sum = inv_sum.cwiseInverse();
}

// fn(first column, width) over parts of x's columns, on the pool (elementwise passes).
template <class T, class Fn>
void for_columns(ThreadPool* pool, const Mat<T>& x, Fn&& fn) {
  for_ranges(pool, x.cols(), x.rows(),
             [&](std::int64_t c0, std::int64_t c1) { fn(Index(c0), Index(c1 - c0)); });
}

}  // namespace

template <class T>
void OffsetAttention<T>::size_lanes(int lanes) {
  lanes_.resize(static_cast<std::size_t>(lanes));
  for (Lane& l : lanes_) {
    l.block.resize(kQueryBlock, n_);
    l.scaled.resize(v_conv_.output().rows(), kQueryBlock);
  }
}

template <class T>
void OffsetAttention<T>::stream_sample(Index b) {
  const auto q = q_conv_.output().middleCols(b * n_, n_);  // C/4 × N
  const auto k = k_conv_.output().middleCols(b * n_, n_);  // C/4 × N
  const auto v = v_conv_.output().middleCols(b * n_, n_);  // C × N
  const Index blocks = (n_ + kQueryBlock - 1) / kQueryBlock;
  ThreadPool* pool = store_->pool();
  const int lanes = static_cast<int>(std::min(blocks, kMaxLanes));
  size_lanes(lanes);
  partial_.resize(n_, lanes);
  for_lanes(pool, lanes, [&](int t) {
    Lane& l = lanes_[static_cast<std::size_t>(t)];
    auto colsum = partial_.col(t);
    colsum.setZero();
    const Index first_block = blocks * t / lanes;
    for (Index blk = first_block; blk < blocks * (t + 1) / lanes; ++blk) {
      const Index i0 = blk * kQueryBlock, w = std::min(kQueryBlock, n_ - i0);
      auto e = l.block.topRows(w);                                   // w × N: queries × keys
      matmul(nullptr, Op::kT, q.middleCols(i0, w), Op::kN, k, e);  // energy of these queries
      softmax_numerators<T>(e, l.row_max, l.inv_sum);                // A_I = diag(inv_sum) · e
      auto vs = l.scaled.leftCols(w);
      vs.noalias() = v.middleCols(i0, w) * l.inv_sum.asDiagonal();  // C × w
      const T beta = blk == first_block ? T(0) : T(1);
      matmul(nullptr, Op::kN, vs, Op::kN, e, l.xr, T(1), beta);  // += v_I · A_I  (C × N)
      colsum.noalias() += e.transpose() * l.inv_sum;                    // += Σ_{i∈I} A(i,j)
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
    xr = lanes_[0].xr.middleCols(c0, c1 - c0);
    for (int l = 1; l < lanes; ++l) xr += lanes_[static_cast<std::size_t>(l)].xr.middleCols(c0, c1 - c0);
    xr.array().rowwise() /= s.segment(c0, c1 - c0).transpose().array();  // · diag(1/s) = v · Â
    diff_.middleCols(b * n_ + c0, c1 - c0) = h_.middleCols(b * n_ + c0, c1 - c0) - xr;
  });
}

template <class T>
void OffsetAttention<T>::backward_sample(Index b, const Mat<T>& dd) {
  const auto q = q_conv_.output().middleCols(b * n_, n_);  // C/4 × N
  const auto k = k_conv_.output().middleCols(b * n_, n_);  // C/4 × N
  const auto v = v_conv_.output().middleCols(b * n_, n_);  // C × N
  const auto dd_b = dd.middleCols(b * n_, n_);             // d(h − x_r) = −d x_r
  const auto s = colsum_.col(b);
  ThreadPool* pool = store_->pool();
  // g = d x_r.  Through x_r = v · A · diag(1/s), with s_j = ε + Σ_i A(i,j):
  //   G = g · diag(1/s)  (C × N),   t_j = G(:,j) · x_r(:,j),
  //   dv = G · Aᵀ,   dA(i,j) = (vᵀ · G)(i,j) − t_j.
  scaled_.resize(v.rows(), n_);
  t_.resize(n_);
  const int out_lanes = column_lanes(n_);
  for_lanes(pool, out_lanes, [&](int t) {
    const auto [c0, c1] = lane_columns(t, out_lanes, n_);
    auto g = scaled_.middleCols(c0, c1 - c0);
    g = -(dd_b.middleCols(c0, c1 - c0).array().rowwise() / s.segment(c0, c1 - c0).transpose().array());
    for (Index j = c0; j < c1; ++j) t_(j) = scaled_.col(j).dot(xr_.col(b * n_ + j));
  });
  // Every block of queries I rebuilds A_I from q and k (a depth-C/4 product) instead of
  // keeping B maps of N × N from the forward pass; then, with A_I = diag(1/Σ) · e:
  //   dv_I = (G · eᵀ) · diag(1/Σ);   dA_I = v_Iᵀ · G − tᵀ;
  //   dE(i,j) = A(i,j)·(dA(i,j) − ρ_i),  ρ_i = Σ_j A(i,j)·dA(i,j)  (the softmax of row i);
  //   dq_I = k · dE_Iᵀ;   dk += q_I · dE_I  (per lane, summed in lane order).
  const Index blocks = (n_ + kQueryBlock - 1) / kQueryBlock;
  const int lanes = static_cast<int>(std::min(blocks, kMaxLanes));
  size_lanes(lanes);
  for_lanes(pool, lanes, [&](int t) {
    Lane& l = lanes_[static_cast<std::size_t>(t)];
    l.grad.resize(kQueryBlock, n_);
    const Index first_block = blocks * t / lanes;
    for (Index blk = first_block; blk < blocks * (t + 1) / lanes; ++blk) {
      const Index i0 = blk * kQueryBlock, w = std::min(kQueryBlock, n_ - i0);
      auto e = l.block.topRows(w);  // w × N
      matmul(nullptr, Op::kT, q.middleCols(i0, w), Op::kN, k, e);
      softmax_numerators<T>(e, l.row_max, l.inv_sum);
      auto dv = dv_.middleCols(b * n_ + i0, w);
      matmul(nullptr, Op::kN, scaled_, Op::kT, e, dv);  // C × w
      dv.array().rowwise() *= l.inv_sum.transpose().array();
      auto d = l.grad.topRows(w);                                                   // w × N
      matmul(nullptr, Op::kT, v.middleCols(i0, w), Op::kN, scaled_, d);  // vᵀ_I · G
      Vec<T>& rho = l.row_max;  // the row maxima are spent
      rho.setZero(w);
      for (Index j = 0; j < n_; ++j) {
        auto dj = d.col(j);
        dj.array() -= t_(j);  // dA
        rho += dj.cwiseProduct(e.col(j));
      }
      rho = rho.cwiseProduct(l.inv_sum);
      for (Index j = 0; j < n_; ++j) {
        auto dj = d.col(j);
        dj = (dj - rho).cwiseProduct(e.col(j)).cwiseProduct(l.inv_sum);  // dE
      }
      auto dq = dq_.middleCols(b * n_ + i0, w);
      matmul(nullptr, Op::kN, k, Op::kT, d, dq);  // C/4 × w
      const T beta = blk == first_block ? T(0) : T(1);
      matmul(nullptr, Op::kN, q.middleCols(i0, w), Op::kN, d, l.dk, T(1), beta);  // C/4 × N
    }
  });
  for_lanes(pool, out_lanes, [&](int t) {
    const auto [c0, c1] = lane_columns(t, out_lanes, n_);
    auto dk = dk_.middleCols(b * n_ + c0, c1 - c0);
    dk = lanes_[0].dk.middleCols(c0, c1 - c0);
    for (int l = 1; l < lanes; ++l) dk += lanes_[static_cast<std::size_t>(l)].dk.middleCols(c0, c1 - c0);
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
  v_conv_.forward(h_);
  colsum_.resize(n_, batch);
  xr_.resize(h_.rows(), h_.cols());
  diff_.resize(h_.rows(), h_.cols());
  for (Index b = 0; b < batch; ++b) stream_sample(b);
  const Mat<T>& r = trans_.forward(diff_, mode);
  y_.resize(h_.rows(), h_.cols());
  for_columns(pool, h_, [&](Index c0, Index w) {
    y_.middleCols(c0, w) = h_.middleCols(c0, w) + r.middleCols(c0, w);
  });
  return y_;
}

template <class T>
const Mat<T>& OffsetAttention<T>::backward(const Mat<T>& dy) {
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
  for (Index b = 0; b < batch_; ++b) backward_sample(b, dd);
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
