// nn::gemm against a double-precision loop: every op(A)/op(B) combination, edge sizes
// around the micro-tile (32 × 12) and the packed blocks, padded leading dimensions,
// alpha/beta, and the split over the pool.
#include "core/nn/gemm.h"
#include "core/nn/thread_pool.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace autorig::nn {
namespace {

struct Case {
  Op op_a, op_b;
  Index m, n, k, lda, ldb, ldc;
  float alpha, beta;
};

struct Operands {
  std::vector<float> a, b, c;
};

Operands random_operands(const Case& t, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1, 1);
  Operands o;
  o.a.resize(static_cast<std::size_t>(t.lda * (t.op_a == Op::kN ? t.k : t.m)));
  o.b.resize(static_cast<std::size_t>(t.ldb * (t.op_b == Op::kN ? t.n : t.k)));
  o.c.resize(static_cast<std::size_t>(t.ldc * t.n));
  for (auto* v : {&o.a, &o.b, &o.c})
    for (float& x : *v) x = u(rng);
  return o;
}

// The expected C: alpha·op(A)·op(B) + beta·C in double; rows past m keep their values.
std::vector<float> reference(const Case& t, const Operands& o) {
  std::vector<float> r = o.c;
  for (Index j = 0; j < t.n; ++j)
    for (Index i = 0; i < t.m; ++i) {
      double s = 0;
      for (Index p = 0; p < t.k; ++p) {
        const double a = t.op_a == Op::kN ? o.a[i + p * t.lda] : o.a[p + i * t.lda];
        const double b = t.op_b == Op::kN ? o.b[p + j * t.ldb] : o.b[j + p * t.ldb];
        s += a * b;
      }
      const double c = t.beta == 0 ? 0.0 : double(t.beta) * o.c[i + j * t.ldc];
      r[i + j * t.ldc] = float(double(t.alpha) * s + c);
    }
  return r;
}

void expect_matches(const Case& t, const std::vector<float>& got, const std::vector<float>& want) {
  const double tol = 1e-5 * (1.0 + double(t.k));
  for (std::size_t e = 0; e < got.size(); ++e) {
    const Index i = Index(e) % t.ldc;
    if (i >= t.m) {
      ASSERT_EQ(got[e], want[e]) << "padding row " << i << " was written";
    } else {
      ASSERT_NEAR(got[e], want[e], tol) << "m=" << t.m << " n=" << t.n << " k=" << t.k
                                        << " op_a=" << int(t.op_a) << " op_b=" << int(t.op_b)
                                        << " at (" << i << ", " << Index(e) / t.ldc << ")";
    }
  }
}

Case random_case(std::mt19937& rng, Index max_m, Index max_n, Index max_k) {
  Case t;
  t.op_a = rng() % 2 ? Op::kN : Op::kT;
  t.op_b = rng() % 2 ? Op::kN : Op::kT;
  t.m = 1 + Index(rng() % max_m);
  t.n = 1 + Index(rng() % max_n);
  t.k = 1 + Index(rng() % max_k);
  t.lda = (t.op_a == Op::kN ? t.m : t.k) + Index(rng() % 3);
  t.ldb = (t.op_b == Op::kN ? t.k : t.n) + Index(rng() % 3);
  t.ldc = t.m + Index(rng() % 3);
  const float alphas[] = {1.0f, -1.0f, 0.37f};
  const float betas[] = {0.0f, 1.0f, -0.5f};
  t.alpha = alphas[rng() % 3];
  t.beta = betas[rng() % 3];
  return t;
}

void run(ThreadPool* pool, const Case& t, Operands& o) {
  gemm(pool, t.op_a, t.op_b, t.m, t.n, t.k, t.alpha, o.a.data(), t.lda, o.b.data(), t.ldb, t.beta,
       o.c.data(), t.ldc);
}

TEST(Gemm, MatchesADoubleLoopAroundTheMicroTile) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    const Case t = random_case(rng, 80, 40, 60);
    Operands o = random_operands(t, rng);
    const auto want = reference(t, o);
    run(nullptr, t, o);
    expect_matches(t, o.c, want);
  }
}

TEST(Gemm, MatchesADoubleLoopAcrossThePackedBlocks) {
  // The blocks are 256 rows, depth 384 and 3072 columns; each shape crosses one or more.
  const Index shapes[][3] = {{300, 40, 20}, {40, 30, 800}, {257, 13, 385}, {20, 3100, 9}, {33, 3085, 390}};
  std::mt19937 rng(11);
  for (const auto& s : shapes)
    for (Op op_a : {Op::kN, Op::kT})
      for (Op op_b : {Op::kN, Op::kT}) {
        const Index m = s[0], n = s[1], k = s[2];
        const Case t{op_a, op_b, m, n, k, (op_a == Op::kN ? m : k) + 1,
                     (op_b == Op::kN ? k : n) + 2, m + 3, 0.37f, -0.5f};
        Operands o = random_operands(t, rng);
        const auto want = reference(t, o);
        run(nullptr, t, o);
        expect_matches(t, o.c, want);
      }
  // With A over one block, op(B) = B is read in place, except with a leading dimension of
  // 1024 floats (its columns would share one L1 set), which is packed: both paths.
  for (Index ldb : {Index(1024), Index(1030)}) {
    const Case t{Op::kN, Op::kN, 300, 40, 50, 300, ldb, 300, 1.0f, 0.0f};
    Operands o = random_operands(t, rng);
    const auto want = reference(t, o);
    run(nullptr, t, o);
    expect_matches(t, o.c, want);
  }
}

TEST(Gemm, BetaZeroNeverReadsC) {
  Case t{Op::kN, Op::kN, 45, 29, 17, 45, 17, 45, 1.0f, 0.0f};
  std::mt19937 rng(1);
  Operands o = random_operands(t, rng);
  for (float& x : o.c) x = std::numeric_limits<float>::quiet_NaN();
  run(nullptr, t, o);
  for (float x : o.c) ASSERT_TRUE(std::isfinite(x));
}

TEST(Gemm, EmptyDepthScalesC) {
  Case t{Op::kN, Op::kT, 5, 4, 0, 5, 4, 5, 1.0f, 0.5f};
  std::mt19937 rng(2);
  Operands o = random_operands(t, rng);
  const auto before = o.c;
  run(nullptr, t, o);
  for (std::size_t e = 0; e < o.c.size(); ++e) ASSERT_FLOAT_EQ(o.c[e], 0.5f * before[e]);
}

TEST(Gemm, ThePoolChangesNoBit) {
  ThreadPool pool(2);
  std::mt19937 rng(3);
  for (const Case& t : {Case{Op::kN, Op::kN, 128, 2000, 200, 128, 200, 128, 1.0f, 0.0f},
                        Case{Op::kT, Op::kN, 1000, 130, 32, 32, 32, 1000, 1.0f, 1.0f},
                        Case{Op::kN, Op::kT, 300, 700, 500, 300, 700, 300, -1.0f, 1.0f}}) {
    Operands serial = random_operands(t, rng);
    Operands pooled = serial;
    run(nullptr, t, serial);
    run(&pool, t, pooled);
    ASSERT_EQ(serial.c, pooled.c);
  }
}

// act(scale·c + shift) + add: k = 800 spans three depth blocks (the finish must come once, at
// the end); n = 20 < m makes the pool split by rows (scale, shift and residual must follow
// the slab).
TEST(Gemm, FinishScalesAndShiftsRowsThenTheActivationOnceThenTheResidual) {
  ThreadPool pool(2);
  std::mt19937 rng(5);
  for (const Case& base : {Case{Op::kN, Op::kN, 70, 33, 800, 70, 800, 71, 1.0f, 0.0f},
                           Case{Op::kT, Op::kN, 700, 20, 50, 50, 50, 700, 1.0f, 1.0f},
                           Case{Op::kN, Op::kT, 45, 13, 0, 45, 13, 45, 1.0f, 0.5f}})
    for (Activation act : {Activation::kNone, Activation::kReLU, Activation::kLeakyReLU})
      for (int extras = 0; extras < 4; ++extras)
        for (ThreadPool* p : {static_cast<ThreadPool*>(nullptr), &pool}) {
          const bool with_residual = extras & 1, with_scale = extras & 2;
          Operands o = random_operands(base, rng);
          std::vector<float> shift(static_cast<std::size_t>(base.m));
          for (float& x : shift) x = float(rng() % 200) / 100.0f - 1.0f;
          std::vector<float> scale(static_cast<std::size_t>(base.m));
          for (float& x : scale) x = float(rng() % 200) / 50.0f - 2.0f;
          const Index add_ld = base.m + 3;
          std::vector<float> residual(static_cast<std::size_t>(add_ld * base.n));
          for (float& x : residual) x = float(rng() % 200) / 50.0f - 2.0f;
          std::vector<float> want = reference(base, o);
          for (Index j = 0; j < base.n; ++j)
            for (Index i = 0; i < base.m; ++i) {
              float& x = want[static_cast<std::size_t>(i + j * base.ldc)];
              if (with_scale) x *= scale[static_cast<std::size_t>(i)];
              x += shift[static_cast<std::size_t>(i)];
              if (act == Activation::kReLU) x = std::max(x, 0.0f);
              if (act == Activation::kLeakyReLU) x = std::max(x, 0.2f * x);
              if (with_residual) x += residual[static_cast<std::size_t>(i + j * add_ld)];
            }
          gemm(p, base.op_a, base.op_b, base.m, base.n, base.k, base.alpha, o.a.data(), base.lda,
               o.b.data(), base.ldb, base.beta, o.c.data(), base.ldc,
               {.shift = shift.data(), .act = act, .add = with_residual ? residual.data() : nullptr,
                .add_ld = add_ld, .scale = with_scale ? scale.data() : nullptr});
          expect_matches(base, o.c, want);
        }
}

// The row maxima of the finished C, max-ed into what the caller put there: across the
// micro-tiles' edges (m = 45, n = 29), several depth blocks (k = 800: only the last one
// counts), on the pool (which then splits by rows), and with nothing to multiply (k = 0).
TEST(Gemm, FinishTakesTheRowMaximaOfTheFinishedC) {
  ThreadPool pool(2);
  std::mt19937 rng(6);
  for (const Case& base : {Case{Op::kT, Op::kN, 45, 29, 32, 32, 32, 45, 1.0f, 0.0f},
                           Case{Op::kN, Op::kN, 70, 300, 800, 70, 800, 71, 1.0f, 0.0f},
                           Case{Op::kN, Op::kT, 45, 13, 0, 45, 13, 45, 1.0f, 0.5f}})
    for (ThreadPool* p : {static_cast<ThreadPool*>(nullptr), &pool}) {
      Operands o = random_operands(base, rng);
      const std::vector<float> want = reference(base, o);
      std::vector<float> row_max(static_cast<std::size_t>(base.m), -std::numeric_limits<float>::infinity());
      row_max[3] = 1e9f;  // a maximum already there stays
      gemm(p, base.op_a, base.op_b, base.m, base.n, base.k, base.alpha, o.a.data(), base.lda,
           o.b.data(), base.ldb, base.beta, o.c.data(), base.ldc,
           {nullptr, Activation::kReLU, row_max.data()});
      for (Index i = 0; i < base.m; ++i) {
        float expected = i == 3 ? 1e9f : 0.0f;  // ReLU: every row's maximum is ≥ 0
        for (Index j = 0; j < base.n; ++j)
          expected = std::max(expected, o.c[static_cast<std::size_t>(i + j * base.ldc)]);
        EXPECT_EQ(row_max[static_cast<std::size_t>(i)], expected) << "row " << i << ", k " << base.k;
        float want_max = 0.0f;
        for (Index j = 0; j < base.n; ++j)
          want_max = std::max(want_max, want[static_cast<std::size_t>(i + j * base.ldc)]);
        if (i != 3) {
          EXPECT_NEAR(row_max[static_cast<std::size_t>(i)], want_max, 1e-5 * (1.0 + double(base.k)));
        }
      }
    }
}

// Maxima per group of columns (a max over each sample's points) with a scratch C: groups
// that end inside a micro-tile (50, and 7 < 12 columns), one depth block (k ≤ 512: C is
// then never stored) or several (k = 600), and the pool (which splits by whole groups, or
// by rows when there are fewer groups than threads).
TEST(Gemm, FinishTakesGroupedRowMaximaWithAScratchC) {
  ThreadPool pool(2);
  std::mt19937 rng(7);
  struct Grouped {
    Case c;
    Index group;
  };
  for (const Grouped& g : {Grouped{{Op::kN, Op::kN, 45, 150, 100, 45, 100, 45, 1.0f, 0.0f}, 50},
                           Grouped{{Op::kT, Op::kN, 70, 148, 600, 600, 600, 70, 1.0f, 0.0f}, 37},
                           Grouped{{Op::kN, Op::kT, 33, 14, 20, 33, 14, 33, 1.0f, 0.0f}, 7},
                           Grouped{{Op::kN, Op::kN, 64, 90, 512, 64, 512, 64, 1.0f, 0.0f}, 90}})
    for (ThreadPool* p : {static_cast<ThreadPool*>(nullptr), &pool}) {
      const Case& t = g.c;
      Operands o = random_operands(t, rng);
      const std::vector<float> want = reference(t, o);
      const Index groups = t.n / g.group, ld = t.m + 2;
      std::vector<float> row_max(static_cast<std::size_t>(ld * groups), -std::numeric_limits<float>::infinity());
      const std::vector<float> c_before = o.c;
      gemm(p, t.op_a, t.op_b, t.m, t.n, t.k, t.alpha, o.a.data(), t.lda, o.b.data(), t.ldb, t.beta,
           o.c.data(), t.ldc,
           {.act = Activation::kLeakyReLU, .row_max = row_max.data(), .max_group = g.group,
            .max_ld = ld, .c_is_scratch = true});
      for (Index q = 0; q < groups; ++q)
        for (Index i = 0; i < ld; ++i) {
          const float got = row_max[static_cast<std::size_t>(i + q * ld)];
          if (i >= t.m) {
            EXPECT_EQ(got, -std::numeric_limits<float>::infinity()) << "padding row " << i << " written";
            continue;
          }
          double expected = -1e30;
          for (Index j = q * g.group; j < (q + 1) * g.group; ++j) {
            const double x = want[static_cast<std::size_t>(i + j * t.ldc)];
            expected = std::max(expected, std::max(x, 0.2 * x));
          }
          EXPECT_NEAR(got, expected, 1e-5 * (1.0 + double(t.k))) << "row " << i << ", group " << q;
        }
      if (float_gemm_kernel() == std::string("avx512-packed-32x12") && t.k <= 512) {
        EXPECT_EQ(o.c, c_before) << "a scratch C in one depth block is never stored";
      }
    }
}

TEST(Gemm, GroupedRowMaximaNeedWholeGroups) {
  std::vector<float> a(4, 1.0f), b(10, 1.0f), c(20), row_max(8);
  EXPECT_THROW(gemm(nullptr, Op::kN, Op::kN, 2, 10, 1, 1.0f, a.data(), 2, b.data(), 1, 0.0f, c.data(), 2,
                    {.row_max = row_max.data(), .max_group = 4, .max_ld = 2}),
               std::invalid_argument);
  EXPECT_THROW(gemm(nullptr, Op::kN, Op::kN, 2, 10, 1, 1.0f, a.data(), 2, b.data(), 1, 0.0f, c.data(), 2,
                    {.c_is_scratch = true}),
               std::invalid_argument);
}

TEST(Gemm, DoubleMatchesADoubleLoop) {
  std::vector<double> a{1, 2, 3, 4, 5, 6}, b{1, 0, -1, 2, 1, 0}, c(4, 9.0);
  // A 2×3 (column-major), B 3×2: C = A·B
  gemm(nullptr, Op::kN, Op::kN, 2, 2, 3, 1.0, a.data(), 2, b.data(), 3, 0.0, c.data(), 2);
  EXPECT_EQ(c, (std::vector<double>{1 - 5, 2 - 6, 2 + 3 * 1 + 0, 4 + 4}));
}

}  // namespace
}  // namespace autorig::nn
