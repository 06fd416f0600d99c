// Semantics of the core/nn building blocks on hand-computed cases.
#include "core/nn/activation.h"
#include "core/nn/thread_pool.h"
#include "core/nn/batchnorm.h"
#include "core/nn/conv_bn_act_max.h"
#include "core/nn/exp2_shifted.h"
#include "core/nn/grouping.h"
#include "core/nn/param_store.h"
#include "core/nn/pooling.h"
#include "core/nn/softmax.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <tuple>

namespace autorig::nn {
namespace {

using M = Mat<double>;

TEST(ParamStore, OneContiguousBufferWithNamedViews) {
  ParamStore<float> store;
  const TensorId a = store.add("a.weight", 2, 3, Init::kOne);
  const TensorId b = store.add("b.bias", 4, 1, Init::kZero);
  store.add_buffer("a.running_var", 3, 1, Init::kOne);
  store.finalize(0);
  EXPECT_EQ(store.size(), 10);
  EXPECT_EQ(store.buffer_size(), 3);
  store.value(b)(2, 0) = 5.f;
  EXPECT_EQ(store.values()[6 + 2], 5.f);  // b starts after a's 6 values
  EXPECT_EQ(store.value(a).sum(), 6.f);
  const auto* bias = store.find_param("b.bias");
  ASSERT_TRUE(bias != nullptr);
  EXPECT_EQ(bias->offset, 6);
  EXPECT_EQ(store.find_param("missing"), nullptr);
}

TEST(ParamStore, RejectsDuplicatesAndMisuse) {
  ParamStore<float> store;
  store.add("x", 1, 1, Init::kZero);
  EXPECT_THROW(store.add("x", 2, 2, Init::kZero), std::invalid_argument);
  EXPECT_THROW(store.add("y", 0, 2, Init::kZero), std::invalid_argument);
  EXPECT_THROW(store.value(0), std::logic_error);
  store.finalize(0);
  EXPECT_THROW(store.add("z", 1, 1, Init::kZero), std::logic_error);
}

TEST(ParamStore, InitializationDependsOnSeedAndNameNotOrder) {
  ParamStore<double> one, two;
  one.add("first", 3, 3, Init::kUniformFanIn, 9);
  one.add("second", 2, 2, Init::kNormal);
  two.add("second", 2, 2, Init::kNormal);
  two.add("first", 3, 3, Init::kUniformFanIn, 9);
  one.finalize(42);
  two.finalize(42);
  EXPECT_EQ(one.value(0), two.value(1));
  EXPECT_EQ(one.value(1), two.value(0));
  EXPECT_LE(one.value(0).cwiseAbs().maxCoeff(), 1.0 / 3.0);  // U(±1/√9)
  ParamStore<double> other;
  other.add("first", 3, 3, Init::kUniformFanIn, 9);
  other.finalize(43);
  EXPECT_NE(one.value(0), other.value(0));
}

TEST(BatchNorm, TrainingUsesBatchStatisticsAndUpdatesRunningOnes) {
  ParamStore<double> store;
  BatchNorm<double> bn(store, "bn", 1);
  store.finalize(0);
  M x(1, 4);
  x << 1, 2, 3, 6;  // mean 3, biased var 3.5, unbiased 14/3
  const M& y = bn.forward(x, Mode::kTrain);
  EXPECT_NEAR(y(0, 0), (1 - 3) / std::sqrt(3.5 + 1e-5), 1e-12);
  EXPECT_NEAR(y.sum(), 0.0, 1e-12);
  EXPECT_NEAR(store.buffer(0)(0, 0), 0.1 * 3, 1e-12);              // running mean
  EXPECT_NEAR(store.buffer(1)(0, 0), 0.9 + 0.1 * 14.0 / 3, 1e-12);  // running var
  const M& yi = bn.forward(x, Mode::kInfer);
  EXPECT_NEAR(yi(0, 3), (6 - 0.3) / std::sqrt(0.9 + 1.4 / 3 * 1 + 1e-5), 1e-12);
}

TEST(BatchNorm, ThePoolChangesNoBit) {
  // 5000 columns: 20 blocks of 256 with a partial one, split between two threads.
  ThreadPool threads(2);
  const Mat<float> x = Mat<float>::Random(24, 5000), dy = Mat<float>::Random(24, 5000);
  ParamStore<float> serial_store, pooled_store;
  BatchNorm<float> serial(serial_store, "bn", 24), pooled(pooled_store, "bn", 24);
  serial_store.finalize(3);
  pooled_store.finalize(3);
  pooled_store.set_pool(&threads);
  ASSERT_EQ(pooled.forward(x, Mode::kTrain), serial.forward(x, Mode::kTrain));
  ASSERT_EQ(pooled.backward(dy), serial.backward(dy));
  const auto grads = [](ParamStore<float>& st) {
    return std::vector<float>(st.grads(), st.grads() + st.size());
  };
  ASSERT_EQ(grads(pooled_store), grads(serial_store));
  ASSERT_EQ(Mat<float>(pooled_store.buffer(1)), Mat<float>(serial_store.buffer(1)));  // running variance
}

TEST(Softmax, ColumnsAndRowsSumToOne) {
  M x(2, 3);
  x << 1, 2, 3, 4, 1000, -1000;  // large values must not overflow
  M rows, cols;
  softmax_forward<double>(Axis::kRows, x, rows);
  softmax_forward<double>(Axis::kCols, x, cols);
  for (Index j = 0; j < 3; ++j) EXPECT_NEAR(rows.col(j).sum(), 1.0, 1e-12);
  for (Index i = 0; i < 2; ++i) EXPECT_NEAR(cols.row(i).sum(), 1.0, 1e-12);
  EXPECT_NEAR(rows(1, 1), 1.0, 1e-12);
  EXPECT_NEAR(rows(0, 0), 1 / (1 + std::exp(3.0)), 1e-12);
}

template <class T>
void check_max_pool_routing(Index rows, Index group, Index groups) {
  Rng rng(static_cast<std::uint64_t>(rows * 100 + group));
  Mat<T> x(rows, group * groups), dy(rows, groups);
  for (Index i = 0; i < x.size(); ++i) x.data()[i] = static_cast<T>(rng.below(4));  // many ties
  for (Index i = 0; i < dy.size(); ++i) dy.data()[i] = static_cast<T>(rng.normal());
  MaxPoolGroups<T> pool;
  const Mat<T> y = pool.forward(x, group, Mode::kTrain);
  const Mat<T> dx = pool.backward(dy);
  for (Index gi = 0; gi < groups; ++gi)
    for (Index r = 0; r < rows; ++r) {
      Index first = gi * group;
      for (Index k = gi * group; k < (gi + 1) * group; ++k)
        if (x(r, k) > x(r, first)) first = k;
      ASSERT_EQ(y(r, gi), x(r, first));
      for (Index k = gi * group; k < (gi + 1) * group; ++k)
        ASSERT_EQ(dx(r, k), k == first ? dy(r, gi) : T(0)) << "row " << r << " column " << k;
    }
}

// The softmax's exp pass in base 2: within 1.8e-7 relative of std::exp2 over the whole range a
// softmax meets (arguments ≤ 0), negligible below float's range, 2^0 = 1 exactly, NaN kept,
// sums added, the tail of a 37-value column (not a multiple of 16) handled.
TEST(Exp2Shifted, MatchesStdExp2OnNonPositiveArguments) {
  constexpr Index n = 37;
  for (float lo : {-1.0f, -30.0f, -130.0f, -300.0f}) {
    std::vector<float> x(n), shift(n), sum(n, 1.0f);
    for (Index i = 0; i < n; ++i) {
      shift[i] = 0.25f * static_cast<float>(i % 5);
      x[i] = shift[i] + lo * static_cast<float>(i) / (n - 1);
    }
    const std::vector<float> arg = [&] {
      std::vector<float> a(n);
      for (Index i = 0; i < n; ++i) a[i] = x[i] - shift[i];
      return a;
    }();
    exp2_shifted_accumulate(x.data(), shift.data(), sum.data(), n);
    for (Index i = 0; i < n; ++i) {
      const double want = std::exp2(double(arg[i]));
      if (want < 1e-37) {
        EXPECT_LE(x[i], 1e-37f) << arg[i];
      } else {
        EXPECT_NEAR(x[i], want, 1.8e-7 * want) << arg[i];
      }
      EXPECT_FLOAT_EQ(sum[i], 1.0f + x[i]);
    }
  }
  std::vector<float> x = {std::nanf(""), 0.0f, -1.0f, -0.5f}, shift(4, 0.0f), sum(4, 0.0f);
  exp2_shifted_accumulate(x.data(), shift.data(), sum.data(), 4);
  EXPECT_TRUE(std::isnan(x[0]));
  EXPECT_EQ(x[1], 1.0f);
  EXPECT_NEAR(x[2], 0.5f, 1e-7f);
  EXPECT_NEAR(x[3], 0.70710678f, 1.3e-7f);
}

TEST(MaxPoolGroups, RoutesToTheFirstMaximumOnEveryLane) {
  for (Index rows : {1, 16, 37}) {
    check_max_pool_routing<float>(rows, 5, 3);
    check_max_pool_routing<double>(rows, 32, 2);
  }
}

TEST(MaxPoolGroups, ThePoolSplitsGroupsOrRowsWithTheSameResult) {
  ThreadPool threads(2);
  // 2 groups of 1024 (split by rows, 37 rows: a partial packet) and 300 groups of 8.
  for (const auto& [rows, groups, group] : {std::tuple<Index, Index, Index>{37, 2, 1024},
                                            std::tuple<Index, Index, Index>{64, 300, 8}}) {
    const Mat<float> x = Mat<float>::Random(rows, groups * group);
    for (Mode mode : {Mode::kInfer, Mode::kTrain}) {
      MaxPoolGroups<float> serial, pooled;
      const Mat<float> want = serial.forward(x, group, mode);
      ASSERT_EQ(pooled.forward(x, group, mode, &threads), want);
      const Mat<float> dy = Mat<float>::Random(rows, groups);
      ASSERT_EQ(pooled.backward(dy), serial.backward(dy));
    }
  }
}

TEST(MaxPoolGroups, RoutesGradientToTheFirstMaximum) {
  M x(1, 6);
  x << 1, 5, 5, 2, 0, 3;
  MaxPoolGroups<double> pool;
  const M& y = pool.forward(x, 3);
  EXPECT_EQ(y(0, 0), 5);
  EXPECT_EQ(y(0, 1), 3);
  M dy(1, 2);
  dy << 10, 20;
  const M& dx = pool.backward(dy);
  M expected(1, 6);
  expected << 0, 10, 0, 0, 0, 20;
  EXPECT_EQ(dx, expected);
  EXPECT_THROW(pool.forward(x, 4), std::invalid_argument);
}

// The fused inference path (maxima in the GEMM finish, the activation never stored)
// against the stored activation max-pooled, in float on the engine's kernel: depth 200
// (one depth block) and 600 (several), groups of 50 columns that end inside micro-tiles,
// with and without the pool.  A backward after it routes like the unfused path.
TEST(ConvBnActMax, InferenceTakesTheMaximaOfTheActivationItNeverStores) {
  ThreadPool pool(2);
  for (Index in : {200, 600})
    for (ThreadPool* p : {static_cast<ThreadPool*>(nullptr), &pool}) {
      ParamStore<float> store;
      ConvBnActMax<float> fused(store, "conv", "bn", in, 70, false, Activation::kLeakyReLU);
      store.finalize(3);
      store.set_pool(p);
      store.buffer(0).setRandom();                                 // running mean
      store.buffer(1) = store.buffer(1).array().abs() + 0.5f;      // running var
      ParamStore<float> ref_store;
      ConvBnAct<float> conv(ref_store, "conv", "bn", in, 70, false, Activation::kLeakyReLU);
      MaxPoolGroups<float> max_pool;
      ref_store.finalize(3);
      ref_store.set_pool(p);
      std::copy(store.values(), store.values() + store.size(), ref_store.values());
      ref_store.buffer(0) = store.buffer(0);
      ref_store.buffer(1) = store.buffer(1);
      const Mat<float> x = Mat<float>::Random(in, 150);

      const Mat<float> got = fused.forward(x, 50, Mode::kInfer);  // 70 × 3
      const Mat<float> want = max_pool.forward(conv.forward(x, Mode::kInfer), 50, Mode::kInfer, p);
      ASSERT_EQ(got.rows(), 70);
      ASSERT_EQ(got.cols(), 3);
      EXPECT_LT((got - want).cwiseAbs().maxCoeff(), 1e-4f * (1.0f + want.cwiseAbs().maxCoeff()));

      const Mat<float> dy = Mat<float>::Random(70, 3);
      store.zero_grad();
      ref_store.zero_grad();
      const Mat<float> dx = fused.backward(dy);
      const Mat<float> dx_want = conv.backward(max_pool.backward(dy));
      EXPECT_EQ(dx, dx_want) << "in " << in;
      EXPECT_TRUE(std::equal(store.grads(), store.grads() + store.size(), ref_store.grads()));
    }
}

TEST(ConvBnActMax, RejectsColumnsThatDoNotSplitIntoGroups) {
  ParamStore<float> store;
  ConvBnActMax<float> fused(store, "conv", "bn", 4, 3, false, Activation::kReLU);
  store.finalize(1);
  EXPECT_THROW(fused.forward(Mat<float>::Zero(4, 10), 4, Mode::kInfer), std::invalid_argument);
}

TEST(Activation, ReluAndLeakyRelu) {
  M x(1, 3);
  x << -2, 0, 3;
  M y;
  activation_forward<double>(Activation::kLeakyReLU, x, y);
  EXPECT_DOUBLE_EQ(y(0, 0), -0.4);
  EXPECT_DOUBLE_EQ(y(0, 2), 3);
  activation_forward<double>(Activation::kReLU, x, y);
  EXPECT_EQ(y.minCoeff(), 0);
}

// The backward runs on SIMD packets with a scalar tail: check every lane and the tail
// against the definition, out of place and in place, in float and double.
template <class T>
void check_activation_backward(Index rows, Index cols) {
  using MT = Mat<T>;
  Rng rng(rows * 31 + cols);
  MT x(rows, cols), dy(rows, cols);
  for (Index i = 0; i < x.size(); ++i) {
    x.data()[i] = i % 7 == 0 ? T(0) : static_cast<T>(rng.normal());
    dy.data()[i] = static_cast<T>(rng.normal());
  }
  for (Activation act : {Activation::kReLU, Activation::kLeakyReLU}) {
    MT y, dx;
    activation_forward<T>(act, x, y);
    activation_backward<T>(act, y, dy, dx);
    MT in_place = dy;
    activation_backward<T>(act, y, in_place, in_place);
    const T slope = act == Activation::kReLU ? T(0) : T(kLeakySlope);
    for (Index i = 0; i < x.size(); ++i) {
      const T xi = x.data()[i];
      ASSERT_EQ(y.data()[i], xi > 0 ? xi : slope * xi) << i;
      const T expected = xi > 0 ? dy.data()[i] : slope * dy.data()[i];
      ASSERT_EQ(dx.data()[i], expected) << "element " << i << " of " << x.size();
      ASSERT_EQ(in_place.data()[i], expected) << i;
    }
  }
  MT wrong(rows + 1, cols), out;
  EXPECT_THROW(activation_backward<T>(Activation::kReLU, wrong, dy, out), std::invalid_argument);
}

TEST(Activation, BackwardMatchesTheDefinitionOnEveryLane) {
  for (Index cols : {1, 3, 16, 37}) {
    check_activation_backward<float>(5, cols);
    check_activation_backward<double>(3, cols);
  }
}

TEST(Dropout, SeededInTrainingIdentityInInference) {
  Rng rng_a(5), rng_b(5);
  Dropout<double> a(0.5, &rng_a), b(0.5, &rng_b);
  const M x = M::Ones(8, 50);
  const M ya = a.forward(x, Mode::kTrain);
  EXPECT_EQ(ya, b.forward(x, Mode::kTrain));
  const double kept = (ya.array() > 0).cast<double>().mean();
  EXPECT_GT(kept, 0.35);
  EXPECT_LT(kept, 0.65);
  EXPECT_EQ(ya.maxCoeff(), 2.0);  // inverted dropout scales by 1/(1−p)
  EXPECT_EQ(a.forward(x, Mode::kInfer), x);
}

TEST(FarthestPointSample, PicksTheFarthestPointEachTime) {
  M xyz(3, 5);
  xyz << 0, 1, 10, 4, 9,
         0, 0, 0, 0, 0,
         0, 0, 0, 0, 0;
  IndexVec idx;
  farthest_point_sample<double>(xyz, 4, idx);
  // start 0 → farthest 10 (idx 2) → then 4 (idx 3: min dist 4 vs 1's 1, 9's 1) → then 1 or 9
  EXPECT_EQ(idx, (IndexVec{0, 2, 3, 1}));
  IndexVec again;
  farthest_point_sample<double>(xyz, 4, again);
  EXPECT_EQ(idx, again);
  EXPECT_THROW(farthest_point_sample<double>(xyz, 6, idx), std::invalid_argument);
}

TEST(Knn, AscendingWithTiesByIndex) {
  M xyz(3, 4);
  xyz << 0, 2, -2, 1,
         0, 0, 0, 0,
         0, 0, 0, 0;
  M centre = M::Zero(3, 1);
  IndexVec idx;
  knn<double>(xyz, centre, 3, idx);
  EXPECT_EQ(idx, (IndexVec{0, 3, 1}));  // 2 and −2 tie at distance 4: lower index first
}

TEST(Knn, SameAsSortingEveryPointByDistanceThenIndex) {
  // Coordinates on a coarse grid, so many distances tie; the reused scratch as in
  // SampleAndGroup.
  Rng rng(9);
  Mat<float> xyz(3, 300), centres(3, 40);
  for (Index i = 0; i < xyz.size(); ++i) xyz.data()[i] = static_cast<float>(rng.below(5));
  for (Index i = 0; i < centres.size(); ++i) centres.data()[i] = static_cast<float>(rng.below(5));
  SearchScratch<float> scratch;
  for (Index k : {1, 7, 32, 300}) {
    IndexVec got;
    knn<float>(xyz, centres, k, got, &scratch);
    for (Index c = 0; c < centres.cols(); ++c) {
      IndexVec all(300);
      std::iota(all.begin(), all.end(), Index{0});
      const auto dist = [&](Index i) { return (xyz.col(i) - centres.col(c)).squaredNorm(); };
      std::stable_sort(all.begin(), all.end(), [&](Index a, Index b) { return dist(a) < dist(b); });
      ASSERT_TRUE(std::equal(all.begin(), all.begin() + k, got.begin() + c * k)) << "k " << k << " centre " << c;
    }
  }
}

TEST(SampleAndGroup, ThePoolSearchesTheSamplesInParallelWithTheSameResult) {
  Rng rng(4);
  Mat<float> xyz(3, 3 * 200);  // batch 3 on 2 threads: one thread takes two samples
  for (Index i = 0; i < xyz.size(); ++i) xyz.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  SampleAndGroup<float> serial(50, 8), parallel(50, 8);
  ThreadPool pool(2);
  for (int round = 0; round < 2; ++round) {  // the second round reuses the scratch
    serial.sample(xyz, 3);
    parallel.sample(xyz, 3, &pool);
    EXPECT_EQ(serial.centres(), parallel.centres());
    EXPECT_EQ(serial.neighbours(), parallel.neighbours());
    EXPECT_EQ(serial.new_xyz(), parallel.new_xyz());
  }
}

TEST(SampleAndGroup, FeaturesAreNeighbourMinusCentreThenCentre) {
  M xyz(3, 4);
  xyz << 0, 1, 5, 6,
         0, 0, 0, 0,
         0, 0, 0, 0;
  M feats(1, 4);
  feats << 10, 20, 30, 40;
  SampleAndGroup<double> group(2, 2);
  const M& g = group.forward(xyz, feats, 1);
  ASSERT_EQ(g.rows(), 2);
  ASSERT_EQ(g.cols(), 4);
  // centres: point 0 then point 3; neighbours of 0: {0, 1}; of 3: {3, 2}
  M expected(2, 4);
  expected << 0, 10, 0, -10,
              10, 10, 40, 40;
  EXPECT_EQ(g, expected);
  EXPECT_EQ(group.new_xyz().col(1), xyz.col(3));
}

}  // namespace
}  // namespace autorig::nn
