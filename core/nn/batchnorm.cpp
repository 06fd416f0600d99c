#include "core/nn/batchnorm.h"

#include "core/nn/batch_stat_reducer.h"

#include <span>
#include <stdexcept>

namespace autorig::nn {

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
  mode_ = mode;
  auto rmean = store_->buffer(running_mean_).col(0);
  auto rvar = store_->buffer(running_var_).col(0);
  if (mode == Mode::kTrain) {
    BatchStatReducer* reducer = store_->batch_stat_reducer();
    double total = static_cast<double>(m);
    if (reducer) {
      // Synchronized: the same two passes over the global batch (sums reduced in double).
      stats_.resize(channels_ + 1);
      stats_.head(channels_) = x.template cast<double>().rowwise().sum();
      stats_[channels_] = static_cast<double>(m);
      reducer->allreduce_sum(std::span<double>(stats_.data(), static_cast<std::size_t>(stats_.size())));
      total = stats_[channels_];
      if (total < 2) throw std::invalid_argument("BatchNorm: training needs more than one value per channel");
      mean_ = (stats_.head(channels_) / total).template cast<T>();
      xhat_ = x.colwise() - mean_;
      stats_.resize(channels_);
      stats_ = xhat_.template cast<double>().array().square().rowwise().sum().matrix();
      reducer->allreduce_sum(std::span<double>(stats_.data(), static_cast<std::size_t>(stats_.size())));
      var_ = (stats_ / total).template cast<T>();
    } else {
      if (m < 2) throw std::invalid_argument("BatchNorm: training needs more than one value per channel");
      mean_ = x.rowwise().mean();
      xhat_ = x.colwise() - mean_;
      var_ = xhat_.array().square().rowwise().sum() / T(m);
    }
    total_ = total;
    inv_std_ = (var_.array() + T(kEps)).rsqrt();
    xhat_.array().colwise() *= inv_std_.array();
    const T k = T(kMomentum);
    rmean = (T(1) - k) * rmean + k * mean_;
    const T unbias = reducer ? T(total / (total - 1)) : T(m) / T(m - 1);
    rvar = (T(1) - k) * rvar + k * var_ * unbias;
  } else {
    // One pass: y = x·γ/σ + (β − μ·γ/σ).
    x_ = &x;
    inv_std_ = (rvar.array() + T(kEps)).rsqrt();
    scale_ = store_->value(weight_).col(0).cwiseProduct(inv_std_);
    shift_ = store_->value(bias_).col(0) - rmean.cwiseProduct(scale_);
    y_ = (x.array().colwise() * scale_.array()).colwise() + shift_.array();
    return y_;
  }
  const auto gamma = store_->value(weight_).col(0);
  const auto beta = store_->value(bias_).col(0);
  y_ = (xhat_.array().colwise() * gamma.array()).colwise() + beta.array();
  return y_;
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
  const auto gamma = store_->value(weight_).col(0);
  if (mode_ == Mode::kInfer) {
    xhat_ = x_->colwise() - store_->buffer(running_mean_).col(0);
    xhat_.array().colwise() *= inv_std_.array();
  }
  store_->grad(weight_).col(0) += (dy.array() * xhat_.array()).rowwise().sum().matrix();
  store_->grad(bias_).col(0) += dy.rowwise().sum();
  scale_ = gamma.array() * inv_std_.array();  // C
  if (mode_ == Mode::kTrain) {
    // dx = γ/σ · (dy − mean(dy) − x̂ · mean(dy ⊙ x̂)), per channel.
    if (BatchStatReducer* reducer = store_->batch_stat_reducer()) {
      // Synchronized: the two channel means of the backward pass over the global batch.
      stats_.resize(2 * channels_);
      stats_.head(channels_) = dy.template cast<double>().rowwise().sum();
      stats_.tail(channels_) = (dy.array() * xhat_.array()).template cast<double>().rowwise().sum().matrix();
      reducer->allreduce_sum(std::span<double>(stats_.data(), static_cast<std::size_t>(stats_.size())));
      mean_ = (stats_.head(channels_) / total_).template cast<T>();
      var_ = (stats_.tail(channels_) / total_).template cast<T>();
    } else {
      mean_ = dy.rowwise().sum() / T(m);
      var_ = (dy.array() * xhat_.array()).rowwise().sum().matrix() / T(m);
    }
    dx_ = dy.colwise() - mean_;
    dx_.array() -= xhat_.array().colwise() * var_.array();
    dx_.array().colwise() *= scale_.array();
  } else {
    dx_ = dy.array().colwise() * scale_.array();
  }
  return dx_;
}

template class BatchNorm<float>;
template class BatchNorm<double>;

}  // namespace autorig::nn
