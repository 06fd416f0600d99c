// Gradient check of synchronized BatchNorm: rank 1 is simulated inside the reducer (its
// data fixed, its statistics computed from the reduced sums), so the loss of the whole
// global batch, Σ y₀⊙R₀ + Σ y₁⊙R₁, is a function of rank 0's input alone, and the
// analytic d loss / d x₀ of the synchronized backward must match central differences —
// including the path through the shared mean and variance into rank 1's outputs.
#include "core/nn/batch_stat_reducer.h"
#include "core/nn/batchnorm.h"
#include "tests/gradcheck.h"

#include <gtest/gtest.h>

namespace autorig::nn {
namespace {

using M = Mat<double>;
constexpr Index kC = 3;

class SimulatedPeer final : public BatchStatReducer {
 public:
  SimulatedPeer(M x, M r, Vec<double> gamma, Vec<double> beta)
      : x_(std::move(x)), r_(std::move(r)), gamma_(std::move(gamma)), beta_(std::move(beta)) {}

  void allreduce_sum(std::span<double> v) override {
    const Index n = x_.cols();
    if (v.size() == kC + 1) {  // forward: Σx and the count
      for (Index c = 0; c < kC; ++c) v[c] += x_.row(c).sum();
      v[kC] += static_cast<double>(n);
      total_ = v[kC];
      mean_.resize(kC);
      for (Index c = 0; c < kC; ++c) mean_[c] = v[c] / total_;
    } else if (v.size() == kC) {  // forward: Σ(x − μ)²; the peer's output follows
      const M centred = x_.colwise() - mean_;
      for (Index c = 0; c < kC; ++c) v[c] += centred.row(c).squaredNorm();
      Vec<double> inv(kC);
      for (Index c = 0; c < kC; ++c) inv[c] = 1.0 / std::sqrt(v[c] / total_ + BatchNorm<double>::kEps);
      xhat_ = centred.array().colwise() * inv.array();
      peer_loss_ = ((xhat_.array().colwise() * gamma_.array()).colwise() + beta_.array()).cwiseProduct(r_.array()).sum();
    } else {  // backward: Σdy, Σdy·x̂ with the peer's dy = R₁
      for (Index c = 0; c < kC; ++c) {
        v[c] += r_.row(c).sum();
        v[kC + c] += r_.row(c).cwiseProduct(xhat_.row(c)).sum();
      }
    }
  }
  double peer_loss() const { return peer_loss_; }

 private:
  M x_, r_;
  Vec<double> gamma_, beta_, mean_;
  M xhat_;
  double total_ = 0, peer_loss_ = 0;
};

TEST(SyncBatchNormGradcheck, InputGradientThroughTheGlobalStatistics) {
  ParamStore<double> store;
  BatchNorm<double> bn(store, "bn", kC);
  store.finalize(1);
  store.value(0) = testing::random_matrix(kC, 1, 5);
  store.value(1) = testing::random_matrix(kC, 1, 6);
  M x = testing::random_matrix(kC, 5, 3);
  const M r0 = testing::random_matrix(kC, 5, 8);
  M x1 = testing::random_matrix(kC, 7, 4);
  x1.array() += 0.7;
  SimulatedPeer peer(x1, testing::random_matrix(kC, 7, 9), store.value(0).col(0), store.value(1).col(0));
  store.set_batch_stat_reducer(&peer);

  auto loss = [&] {
    const double own = (bn.forward(x, Mode::kTrain).array() * r0.array()).sum();
    return own + peer.peer_loss();  // after the forward, which computed the peer's outputs
  };
  loss();
  store.zero_grad();
  const M dx = bn.backward(r0);
  testing::expect_gradient_ok(testing::check_gradient(loss, x.data(), x.size(), dx.data()), "sync batchnorm input");
}

}  // namespace
}  // namespace autorig::nn
