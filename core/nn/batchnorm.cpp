#include "core/nn/batchnorm.h"

#include "core/nn/batch_stat_reducer.h"
#include "core/nn/thread_pool.h"

#include <algorithm>
#include <span>
#include <stdexcept>

namespace autorig::nn {
namespace {

// Per-channel passes over a C × M activation, one column at a time (contiguous, SIMD
// across the channels), each in a single sweep.  Sums run in blocks of kBlock columns
// that are then added, which keeps float rounding at about √(M/kBlock)·kBlock·ε
// instead of M·ε for M = B·N·K ≈ 10⁵ columns.  The blocks are the unit of the split over
// the pool: each block's partial sum is the same on any thread, and the partials are
// added in block order, so the pool changes no bit.
constexpr Index kBlock = 256;

// fn(j0, j1) over ranges of whole blocks covering [0, m), on the pool when it pays.
template <class Fn>
void for_column_ranges(ThreadPool* pool, Index rows, Index m, Fn&& fn) {
  const Index blocks = (m + kBlock - 1) / kBlock;
  for_ranges(pool, blocks, rows * kBlock, [&](std::int64_t b0, std::int64_t b1) {
    fn(Index(b0) * kBlock, std::min(m, Index(b1) * kBlock));
  });
}

// sum = Σ_m x(:, m)   (and sum_xy = Σ_m x(:, m) ⊙ y(:, m) when y is given)
// part, part_xy: C × blocks scratch (kept by the caller, so a step does not allocate).
template <class T>
void channel_sums(ThreadPool* pool, const Mat<T>& x, const Mat<T>* y, Vec<T>& sum, Vec<T>* sum_xy,
                  Mat<T>& part, Mat<T>& part_xy) {
  const Index c = x.rows(), m = x.cols(), blocks = (m + kBlock - 1) / kBlock;
  part.resize(c, blocks);
  if (y) part_xy.resize(c, blocks);
  for_column_ranges(pool, c, m, [&](Index a, Index z) {
    for (Index j0 = a; j0 < z; j0 += kBlock) {
      const Index j1 = std::min(m, j0 + kBlock);
      auto block = part.col(j0 / kBlock);
      block = x.col(j0);
      for (Index j = j0 + 1; j < j1; ++j) block += x.col(j);
      if (!y) continue;
      auto block_xy = part_xy.col(j0 / kBlock);
      block_xy = x.col(j0).cwiseProduct(y->col(j0));
      for (Index j = j0 + 1; j < j1; ++j) block_xy.array() += x.col(j).array() * y->col(j).array();
    }
  });
  sum.setZero(c);
  for (Index bi = 0; bi < blocks; ++bi) sum += part.col(bi);
  if (sum_xy) {
    sum_xy->setZero(c);
    for (Index bi = 0; bi < blocks; ++bi) *sum_xy += part_xy.col(bi);
  }
}

// Σ_m (x(:, m) − mean)²
template <class T>
void centred_square_sums(ThreadPool* pool, const Mat<T>& x, const Vec<T>& mean, Vec<T>& out,
                         Mat<T>& part) {
  const Index c = x.rows(), m = x.cols(), blocks = (m + kBlock - 1) / kBlock;
  part.resize(c, blocks);
  for_column_ranges(pool, c, m, [&](Index a, Index z) {
    for (Index j0 = a; j0 < z; j0 += kBlock) {
      auto block = part.col(j0 / kBlock);
      block.setZero();
      for (Index j = j0; j < std::min(m, j0 + kBlock); ++j)
        block.array() += (x.col(j) - mean).array().square();
    }
  });
  out.setZero(c);
  for (Index bi = 0; bi < blocks; ++bi) out += part.col(bi);
}

}  // namespace

template <class T>
BatchNorm<T>::BatchNorm(ParamStore<T>& store, const std::string& name, Index channels)
    : store_(&store), channels_(channels) {
  weight_ = store.add(name + ".weight", channels, 1, Init::kOne);
  bias_ = store.add(name + ".bias", channels, 1, Init::kZero);
  running_mean_ = store.add_buffer(name + ".running_mean", channels, 1, Init::kZero);
  running_var_ = store.add_buffer(name + ".running_var", channels, 1, Init::kOne);
}

template <class T>
Mat<T>& BatchNorm<T>::forward(const Mat<T>& x, Mode mode) {
  if (x.rows() != channels_)
    throw std::invalid_argument("BatchNorm: input has " + std::to_string(x.rows()) +
                                " channels, expected " + std::to_string(channels_));
  const Index m = x.cols();
  ThreadPool* pool = store_->pool();
  mode_ = mode;
  auto rmean = store_->buffer(running_mean_).col(0);
  auto rvar = store_->buffer(running_var_).col(0);
  if (mode == Mode::kTrain) {
    // Two reading passes (the mean, then the centred variance) and one writing both x̂
    // and y.  Synchronized: each pass's sums are reduced over the ranks (in double).
    BatchStatReducer* reducer = store_->batch_stat_reducer();
    channel_sums<T>(pool, x, nullptr, mean_, nullptr, part_, part_xy_);
    double total = static_cast<double>(m);
    if (reducer) {  // Σx and the column count
      stats_.resize(channels_ + 1);
      stats_.head(channels_) = mean_.template cast<double>();
      stats_[channels_] = total;
      reducer->allreduce_sum(std::span<double>(stats_.data(), static_cast<std::size_t>(stats_.size())));
      total = stats_[channels_];
    }
    if (total < 2) throw std::invalid_argument("BatchNorm: training needs more than one value per channel");
    mean_ = reducer ? Vec<T>((stats_.head(channels_) / total).template cast<T>()) : Vec<T>(mean_ / T(m));
    centred_square_sums<T>(pool, x, mean_, var_, part_);
    if (reducer) {
      stats_ = var_.template cast<double>();
      reducer->allreduce_sum(std::span<double>(stats_.data(), static_cast<std::size_t>(stats_.size())));
      var_ = (stats_ / total).template cast<T>();
    } else {
      var_ /= T(m);
    }
    total_ = total;
    inv_std_ = (var_.array() + T(kEps)).rsqrt();
    const T k = T(kMomentum);
    rmean = (T(1) - k) * rmean + k * mean_;
    rvar = (T(1) - k) * rvar + k * var_ * T(total / (total - 1));
    const auto gamma = store_->value(weight_).col(0);
    const auto beta = store_->value(bias_).col(0);
    xhat_.resize(channels_, m);
    y_.resize(channels_, m);
    for_column_ranges(pool, channels_, m, [&](Index j0, Index j1) {
      for (Index j = j0; j < j1; ++j) {
        xhat_.col(j) = (x.col(j) - mean_).cwiseProduct(inv_std_);
        y_.col(j) = xhat_.col(j).cwiseProduct(gamma) + beta;
      }
    });
    return y_;
  } else {
    // One pass: y = x·γ/σ + (β − μ·γ/σ).
    x_ = &x;
    inv_std_ = (rvar.array() + T(kEps)).rsqrt();
    scale_ = store_->value(weight_).col(0).cwiseProduct(inv_std_);
    shift_ = store_->value(bias_).col(0) - rmean.cwiseProduct(scale_);
    y_ = (x.array().colwise() * scale_.array()).colwise() + shift_.array();
    return y_;
  }
}

template <class T>
void BatchNorm<T>::inference_affine(Vec<T>& scale, Vec<T>& shift) {
  const auto rvar = store_->buffer(running_var_).col(0);
  scale = store_->value(weight_).col(0).array() * (rvar.array() + T(kEps)).rsqrt();
  shift = store_->value(bias_).col(0) - store_->buffer(running_mean_).col(0).cwiseProduct(scale);
}

template <class T>
const Mat<T>& BatchNorm<T>::backward(const Mat<T>& dy) {
  const Index m = dy.cols();
  ThreadPool* pool = store_->pool();
  const auto gamma = store_->value(weight_).col(0);
  if (mode_ == Mode::kInfer) {
    xhat_ = x_->colwise() - store_->buffer(running_mean_).col(0);
    xhat_.array().colwise() *= inv_std_.array();
  }
  // One pass for both sums: Σdy (dβ) and Σdy ⊙ x̂ (dγ), this rank's columns.
  channel_sums<T>(pool, dy, &xhat_, mean_, &var_, part_, part_xy_);
  store_->grad(weight_).col(0) += var_;
  store_->grad(bias_).col(0) += mean_;
  scale_ = gamma.array() * inv_std_.array();  // C
  if (mode_ == Mode::kTrain) {
    // dx = γ/σ · (dy − mean(dy) − x̂ · mean(dy ⊙ x̂)), per channel, in one pass; the two
    // means over the global batch when synchronized.
    if (BatchStatReducer* reducer = store_->batch_stat_reducer()) {
      stats_.resize(2 * channels_);
      stats_.head(channels_) = mean_.template cast<double>();
      stats_.tail(channels_) = var_.template cast<double>();
      reducer->allreduce_sum(std::span<double>(stats_.data(), static_cast<std::size_t>(stats_.size())));
      mean_ = (stats_.head(channels_) / total_).template cast<T>();
      var_ = (stats_.tail(channels_) / total_).template cast<T>();
    } else {
      mean_ /= T(m);
      var_ /= T(m);
    }
    dx_.resize(channels_, m);
    for_column_ranges(pool, channels_, m, [&](Index j0, Index j1) {
      for (Index j = j0; j < j1; ++j)
        dx_.col(j) = ((dy.col(j) - mean_) - xhat_.col(j).cwiseProduct(var_)).cwiseProduct(scale_);
    });
  } else {
    dx_ = dy.array().colwise() * scale_.array();
  }
  return dx_;
}

template class BatchNorm<float>;
template class BatchNorm<double>;

}  // namespace autorig::nn
