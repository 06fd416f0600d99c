// Adam/AdamW, gradient clipping, the learning-rate schedule and checkpoints.
#include "core/nn/checkpoint.h"
#include "core/nn/lr_schedule.h"
#include "core/nn/optimizer.h"
#include "core/nn/param_store.h"
#include "core/nn/rng.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <zlib.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

namespace autorig::nn {

// Readable parameter values in test names ("GetParam() = adamw").
void PrintTo(AdamVariant v, std::ostream* os) { *os << variant_name(v); }

namespace {

using json = nlohmann::json;

// =================================================================================== Adam

// The problem shared by the formula reference and the PyTorch values below.
const std::vector<double> kP0 = {0.5, -1.25, 2.0, 0.0};
const std::vector<std::vector<double>> kGrads = {
    {0.1, -0.2, 0.3, 1e-3}, {-0.05, 0.4, 0.3, 0.0}, {0.2, 0.1, -0.6, -2.0}};
constexpr double kLr = 0.01, kB1 = 0.9, kB2 = 0.999, kEps = 1e-8, kWd = 0.1;

// Relative tolerance for double results: the formulas may be evaluated with or without
// fused multiply-adds depending on the build, a few ulps apart.
void expect_rel(double got, double want, double rel = 1e-14) {
  EXPECT_NEAR(got, want, rel * std::fabs(want) + 1e-300) << "want " << want;
}

AdamConfig config(AdamVariant v) { return AdamConfig{v, kLr, kB1, kB2, kEps, kWd}; }

// The algorithm as written in PyTorch's documentation, in double, one element at a time.
struct Reference {
  std::vector<double> p, m, v;
  int t = 0;
  void step(AdamVariant variant, const std::vector<double>& g) {
    ++t;
    for (std::size_t i = 0; i < p.size(); ++i) {
      double gi = g[i];
      if (variant == AdamVariant::kAdam) gi += kWd * p[i];
      else p[i] -= kLr * kWd * p[i];
      m[i] = kB1 * m[i] + (1 - kB1) * gi;
      v[i] = kB2 * v[i] + (1 - kB2) * gi * gi;
      const double mhat = m[i] / (1 - std::pow(kB1, t));
      const double vhat = v[i] / (1 - std::pow(kB2, t));
      p[i] -= kLr * mhat / (std::sqrt(vhat) + kEps);
    }
  }
};

template <class T>
struct Trained {
  std::vector<T> p;
  AdamOptimizer<T> opt;
};

template <class T>
Trained<T> run(AdamVariant variant, std::size_t steps) {
  auto opt = AdamOptimizer<T>::create(config(variant), static_cast<Index>(kP0.size()));
  EXPECT_TRUE(opt.ok()) << opt.status();
  Trained<T> r{std::vector<T>(kP0.begin(), kP0.end()), *std::move(opt)};
  for (std::size_t s = 0; s < steps; ++s) {
    const std::vector<T> g(kGrads[s].begin(), kGrads[s].end());
    EXPECT_TRUE(r.opt.step(r.p.data(), g.data(), static_cast<Index>(g.size())).ok());
  }
  return r;
}

class AdamVariants : public ::testing::TestWithParam<AdamVariant> {};

TEST_P(AdamVariants, MatchesTheFormulasForThreeSteps) {
  const AdamVariant variant = GetParam();
  Reference ref{kP0, std::vector<double>(4, 0.0), std::vector<double>(4, 0.0)};
  for (std::size_t s = 1; s <= 3; ++s) {
    ref.step(variant, kGrads[s - 1]);
    const Trained<double> d = run<double>(variant, s);
    const Trained<float> f = run<float>(variant, s);
    EXPECT_EQ(d.opt.step_count(), static_cast<std::int64_t>(s));
    for (std::size_t i = 0; i < 4; ++i) {
      SCOPED_TRACE(::testing::Message() << "step " << s << " element " << i);
      expect_rel(d.p[i], ref.p[i]);
      expect_rel(d.opt.m()[i], ref.m[i]);
      expect_rel(d.opt.v()[i], ref.v[i]);
      EXPECT_NEAR(f.p[i], ref.p[i], 1e-6);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Optim, AdamVariants, ::testing::Values(AdamVariant::kAdam, AdamVariant::kAdamW),
                         [](const auto& pi) { return std::string(variant_name(pi.param)); });

// Values computed independently with PyTorch 1.13 (/usr/bin/python3):
//   import torch
//   p0 = [0.5, -1.25, 2.0, 0.0]
//   gs = [[0.1, -0.2, 0.3, 1e-3], [-0.05, 0.4, 0.3, 0.0], [0.2, 0.1, -0.6, -2.0]]
//   for dtype in (torch.float32, torch.float64):
//       for cls in (torch.optim.Adam, torch.optim.AdamW):
//           p = torch.tensor(p0, dtype=dtype, requires_grad=True)
//           opt = cls([p], lr=0.01, betas=(0.9, 0.999), eps=1e-8, weight_decay=0.1)
//           for g in gs:
//               p.grad = torch.tensor(g, dtype=dtype); opt.step()
//           print(p.tolist(), opt.state[p]["exp_avg"].tolist(), opt.state[p]["exp_avg_sq"].tolist())
TEST(Adam, MatchesPyTorchAfterThreeSteps) {
  const double adam_p[] = {0.4752235505715115, -1.2391307839193157, 1.9764451634267128,
                           -0.0030852178257852894};
  const double adamw_p[] = {0.4792796683031988, -1.2440876252102298, 1.9747924819554075,
                            -0.01028814952455084};
  const double adamw_m[] = {0.023599999999999996, 0.029799999999999993, -0.008699999999999992,
                            -0.19991899999999996};
  const double adamw_v[] = {5.2477510000000055e-05, 0.00020976004000000022, 0.0005397300900000004,
                            0.004000000998001004};
  // torch float32 results
  const float adam_p32[] = {0.4752235412597656f, -1.2391308546066284f, 1.9764450788497925f,
                            -0.003085218369960785f};
  const float adamw_p32[] = {0.47927966713905334f, -1.24408757686615f, 1.9747925996780396f,
                             -0.010288150981068611f};

  const Trained<double> a = run<double>(AdamVariant::kAdam, 3);
  const Trained<double> w = run<double>(AdamVariant::kAdamW, 3);
  const Trained<float> a32 = run<float>(AdamVariant::kAdam, 3);
  const Trained<float> w32 = run<float>(AdamVariant::kAdamW, 3);
  for (int i = 0; i < 4; ++i) {
    expect_rel(a.p[i], adam_p[i]);
    expect_rel(w.p[i], adamw_p[i]);
    expect_rel(w.opt.m()[i], adamw_m[i]);
    expect_rel(w.opt.v()[i], adamw_v[i]);
    // Float: PyTorch fuses some multiply-adds, so allow a few ulps.
    EXPECT_NEAR(a32.p[i], adam_p32[i], 4e-7f);
    EXPECT_NEAR(w32.p[i], adamw_p32[i], 4e-7f);
  }
}

TEST(Adam, FirstStepMovesEachParameterByLrTimesSignWithoutDecay) {
  AdamConfig c = config(AdamVariant::kAdamW);
  c.weight_decay = 0.0;
  auto opt = AdamOptimizer<double>::create(c, 3);
  ASSERT_TRUE(opt.ok());
  std::vector<double> p = {1.0, 1.0, 1.0};
  const std::vector<double> g = {1e-3, -5.0, 0.0};
  ASSERT_TRUE(opt->step(p.data(), g.data(), 3).ok());
  // m̂ = g, v̂ = g²: Δ = −lr·g / (|g| + eps)
  EXPECT_NEAR(p[0], 1.0 - kLr * 1e-3 / (1e-3 + kEps), 1e-15);
  EXPECT_NEAR(p[1], 1.0 + kLr * 5.0 / (5.0 + kEps), 1e-15);
  EXPECT_EQ(p[2], 1.0);
}

TEST(Adam, DecoupledDecayDiffersFromL2) {
  // Zero gradients: AdamW only shrinks p by (1 − lr·wd) per step; Adam's L2 term becomes
  // a gradient of wd·p, so Adam moves each parameter by about lr per step.
  const std::vector<double> zero(2, 0.0);
  auto w = AdamOptimizer<double>::create(config(AdamVariant::kAdamW), 2);
  auto a = AdamOptimizer<double>::create(config(AdamVariant::kAdam), 2);
  ASSERT_TRUE(w.ok() && a.ok());
  std::vector<double> pw = {2.0, -3.0}, pa = pw;
  for (int s = 0; s < 2; ++s) {
    ASSERT_TRUE(w->step(pw.data(), zero.data(), 2).ok());
    ASSERT_TRUE(a->step(pa.data(), zero.data(), 2).ok());
  }
  const double f = (1 - kLr * kWd) * (1 - kLr * kWd);
  EXPECT_NEAR(pw[0], 2.0 * f, 1e-15);
  EXPECT_NEAR(pw[1], -3.0 * f, 1e-15);
  EXPECT_NEAR(pa[0], 2.0 - 2 * kLr, 1e-5);  // ≈ lr per step (the L2 gradient changes a little)
  EXPECT_NEAR(pa[1], -3.0 + 2 * kLr, 1e-5);
}

TEST(Adam, NoDecayRangesAreExcludedFromWeightDecay) {
  auto w = AdamOptimizer<float>::create(config(AdamVariant::kAdamW), 6);
  ASSERT_TRUE(w.ok());
  // Unsorted and overlapping: merged to [1, 3) and [4, 5).
  ASSERT_TRUE(w->set_no_decay({{4, 5}, {1, 2}, {2, 3}, {5, 5}}).ok());
  EXPECT_EQ(w->no_decay(), (std::vector<ElementRange>{{1, 3}, {4, 5}}));
  std::vector<float> p(6, 1.0f);
  const std::vector<float> zero(6, 0.0f);
  ASSERT_TRUE(w->step(p.data(), zero.data(), 6).ok());
  const float decayed = static_cast<float>(1.0 - kLr * kWd);
  EXPECT_EQ(p, (std::vector<float>{decayed, 1, 1, decayed, 1, decayed}));
  EXPECT_EQ(w->set_no_decay({{5, 7}}).code(), absl::StatusCode::kInvalidArgument);
}

TEST(Adam, NoDecayRangesSelectBiasesAndBatchNormByName) {
  ParamStore<float> s;
  s.add("conv1.weight", 8, 3, Init::kUniformFanIn, 3);  // [0, 24)
  s.add("bn1.weight", 8, 1, Init::kOne);                 // [24, 32)  BN: has running_mean
  s.add("bn1.bias", 8, 1, Init::kZero);                  // [32, 40)
  s.add("fc.weight", 4, 8, Init::kUniformFanIn, 8);      // [40, 72)
  s.add("fc.bias", 4, 1, Init::kUniformFanIn, 8);        // [72, 76)
  s.add("gate.weight", 4, 1, Init::kOne);                // [76, 80)  no running_mean: decays
  s.add("queries", 4, 2, Init::kNormal);                 // [80, 88)
  s.add_buffer("bn1.running_mean", 8, 1, Init::kZero);
  s.add_buffer("bn1.running_var", 8, 1, Init::kOne);
  s.finalize(1);
  EXPECT_EQ(no_decay_ranges(s), (std::vector<ElementRange>{{24, 40}, {72, 76}}));
}

TEST(Adam, RejectsInvalidConfigsAndSizes) {
  const auto bad = [](auto mutate) {
    AdamConfig c;
    mutate(c);
    return AdamOptimizer<float>::create(c, 4).status();
  };
  EXPECT_EQ(bad([](AdamConfig& c) { c.lr = -1e-3; }).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](AdamConfig& c) { c.beta1 = 1.0; }).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](AdamConfig& c) { c.beta2 = -0.1; }).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](AdamConfig& c) { c.eps = std::nan(""); }).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](AdamConfig& c) { c.weight_decay = -1; }).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad([](AdamConfig& c) { c.lr = -1; }).message().find("lr"), std::string::npos);

  auto opt = AdamOptimizer<float>::create(AdamConfig{}, 4);
  ASSERT_TRUE(opt.ok());
  std::vector<float> p(5), g(5);
  const absl::Status st = opt->step(p.data(), g.data(), 5);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("optimizer holds 4"), std::string::npos) << st;
  EXPECT_EQ(opt->step_count(), 0);  // a rejected step is not counted
  EXPECT_EQ(opt->set_lr(-1).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(opt->set_state(std::vector<float>(3), std::vector<float>(4), 1).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(opt->set_state(std::vector<float>(4), std::vector<float>(4), -1).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(parse_variant("sgd").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(*parse_variant(variant_name(AdamVariant::kAdam)), AdamVariant::kAdam);
}

TEST(Adam, ResumingFromSavedStateIsBitwiseIdentical) {
  const Trained<float> full = run<float>(AdamVariant::kAdamW, 3);
  Trained<float> first = run<float>(AdamVariant::kAdamW, 2);
  auto resumed = AdamOptimizer<float>::create(config(AdamVariant::kAdamW), 4);
  ASSERT_TRUE(resumed.ok());
  ASSERT_TRUE(resumed->set_state(first.opt.m(), first.opt.v(), first.opt.step_count()).ok());
  const std::vector<float> g(kGrads[2].begin(), kGrads[2].end());
  ASSERT_TRUE(resumed->step(first.p.data(), g.data(), 4).ok());
  EXPECT_EQ(first.p, full.p);
  EXPECT_EQ(resumed->m(), full.opt.m());
  EXPECT_EQ(resumed->v(), full.opt.v());
  EXPECT_EQ(resumed->step_count(), 3);
}

// ============================================================================== clipping

TEST(ClipGradNorm, ScalesToMaxNormAndReturnsThePreClipNorm) {
  // torch: p.grad = [3, -4, 12]; clip_grad_norm_([p], 6.5) → 13.0, [1.4999998807907104,
  // -1.9999998807907104, 5.999999523162842]
  std::vector<float> g = {3, -4, 12};
  auto n = clip_grad_norm(g.data(), 3, 6.5);
  ASSERT_TRUE(n.ok());
  EXPECT_DOUBLE_EQ(*n, 13.0);
  EXPECT_FLOAT_EQ(g[0], 1.4999998807907104f);
  EXPECT_FLOAT_EQ(g[1], -1.9999998807907104f);
  EXPECT_FLOAT_EQ(g[2], 5.999999523162842f);
  const double coef = 6.5 / (13.0 + 1e-6);
  EXPECT_NEAR(g[2], 12.0 * coef, 1e-6);
}

TEST(ClipGradNorm, LeavesSmallGradientsUntouched) {
  std::vector<double> g = {0.3, -0.4};
  const std::vector<double> before = g;
  auto n = clip_grad_norm(g.data(), 2, 0.5);
  ASSERT_TRUE(n.ok());
  EXPECT_DOUBLE_EQ(*n, 0.5);
  EXPECT_LT(g[0], before[0]);  // at norm == max_norm PyTorch still scales, by 0.5 / (0.5 + 1e-6)
  g = before;
  n = clip_grad_norm(g.data(), 2, 1.0);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(g, before);
}

TEST(ClipGradNorm, NonFiniteNormLeavesGradientsAndBadMaxNormIsRejected) {
  std::vector<float> g = {1.0f, std::numeric_limits<float>::infinity(), 2.0f};
  const std::vector<float> before = g;
  auto n = clip_grad_norm(g.data(), 3, 1.0);
  ASSERT_TRUE(n.ok());
  EXPECT_TRUE(std::isinf(*n));
  EXPECT_EQ(g, before);
  g[1] = std::nanf("");
  n = clip_grad_norm(g.data(), 3, 1.0);
  ASSERT_TRUE(n.ok());
  EXPECT_TRUE(std::isnan(*n));
  EXPECT_EQ(clip_grad_norm(g.data(), 3, -1.0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(clip_grad_norm(g.data(), 3, std::nan("")).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ClipGradNorm, HugeDoubleGradientsDoNotOverflowTheNorm) {
  std::vector<double> g = {3e200, 4e200};
  auto n = clip_grad_norm(g.data(), 2, 1.0);
  ASSERT_TRUE(n.ok());
  EXPECT_NEAR(*n / 5e200, 1.0, 1e-15);
  EXPECT_NEAR(g[0], 0.6, 1e-12);
  EXPECT_NEAR(g[1], 0.8, 1e-12);
}

// ============================================================================== schedule

TEST(LrSchedule, ConstantThroughWarmupThenLinearToLrEndAtTheLastEpoch) {
  auto s = LrSchedule::create({1e-3, 1e-5, 10, 3});
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->lr(0), 1e-3);
  EXPECT_EQ(s->lr(2), 1e-3);   // last warmup epoch
  EXPECT_EQ(s->lr(3), 1e-3);   // decay starts from lr
  EXPECT_NEAR(s->lr(4), 1e-3 - (1e-3 - 1e-5) / 6, 1e-18);
  EXPECT_NEAR(s->lr(6), (1e-3 + 1e-5) / 2, 1e-18);  // halfway through epochs 3..9
  EXPECT_EQ(s->lr(9), 1e-5);   // last epoch: exactly lr_end
  EXPECT_EQ(s->lr(-5), 1e-3);  // clamped
  EXPECT_EQ(s->lr(50), 1e-5);
  for (int e = 1; e < 10; ++e) EXPECT_LE(s->lr(e), s->lr(e - 1));
}

TEST(LrSchedule, EdgeCases) {
  auto all_warm = LrSchedule::create({0.1, 0.01, 5, 5});  // W = E: never decays
  ASSERT_TRUE(all_warm.ok());
  EXPECT_EQ(all_warm->lr(4), 0.1);
  auto one_left = LrSchedule::create({0.1, 0.01, 5, 4});  // W = E − 1: last epoch is lr_end
  ASSERT_TRUE(one_left.ok());
  EXPECT_EQ(one_left->lr(3), 0.1);
  EXPECT_EQ(one_left->lr(4), 0.01);
  auto no_warm = LrSchedule::create({0.1, 0.0, 3, 0});
  ASSERT_TRUE(no_warm.ok());
  EXPECT_EQ(no_warm->lr(0), 0.1);
  EXPECT_DOUBLE_EQ(no_warm->lr(1), 0.05);
  EXPECT_EQ(no_warm->lr(2), 0.0);
  auto single = LrSchedule::create({0.1, 0.01, 1, 0});
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(single->lr(0), 0.01);
}

TEST(LrSchedule, RejectsInvalidConfigs) {
  const auto err = [](LrScheduleConfig c) { return LrSchedule::create(c).status(); };
  const struct {
    LrScheduleConfig c;
    const char* substr;
  } cases[] = {
      {{1e-3, 1e-5, 10, 11}, "exceeds epochs"},
      {{1e-3, 1e-5, 10, -1}, "negative warmup"},
      {{-1e-3, 1e-5, 10, 0}, "invalid lr "},
      {{1e-3, -1e-5, 10, 0}, "invalid lr_end"},
      {{std::nan(""), 1e-5, 10, 0}, "invalid lr "},
      {{1e-3, 1e-5, 0, 0}, "epochs must be"},
  };
  for (const auto& k : cases) {
    const absl::Status st = err(k.c);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << k.substr;
    EXPECT_NE(st.message().find(k.substr), std::string::npos) << st;
  }
}

// ================================================================================= float16

TEST(Float16, KnownValuesMatchPyTorch) {
  // torch.tensor([x], dtype=torch.float32).half().view(torch.int16)
  const struct {
    float x;
    std::uint16_t h;
  } cases[] = {{0.1f, 0x2e66},       {1.0f, 0x3c00},        {65504.0f, 0x7bff},
               {65519.0f, 0x7bff},   {65520.0f, 0x7c00},    {0x1p-24f, 0x0001},
               {0x1p-25f, 0x0000},   {0x1.8p-25f, 0x0001},  {0x1.8p-24f, 0x0002},
               {1e-5f, 0x00a8},      {-2.5f, 0xc100},       {0.333333333f, 0x3555},
               {1.00048828125f, 0x3c00}, {1.00146484375f, 0x3c02}, {-0.0f, 0x8000}};
  for (const auto& c : cases) EXPECT_EQ(float_to_half(c.x), c.h) << c.x;
  EXPECT_EQ(float_to_half(std::numeric_limits<float>::infinity()), 0x7c00);
  EXPECT_TRUE(std::isnan(half_to_float(float_to_half(std::nanf("")))));
}

TEST(Float16, EveryHalfRoundTripsAndEveryMidpointRoundsToEven) {
  for (std::uint32_t h = 0; h < 0x10000; ++h) {
    const auto hh = static_cast<std::uint16_t>(h);
    if ((hh & 0x7c00) == 0x7c00 && (hh & 0x3ff) != 0) continue;  // NaN
    ASSERT_EQ(float_to_half(half_to_float(hh)), hh) << std::hex << h;
  }
  // Between consecutive positive finite halves a < b: just below the midpoint → a, just
  // above → b, at it → the even one.  The midpoint is exact in float.
  for (std::uint16_t a = 0; a < 0x7bff; ++a) {
    const auto b = static_cast<std::uint16_t>(a + 1);
    const float mid = (half_to_float(a) + half_to_float(b)) / 2;
    ASSERT_EQ(float_to_half(std::nextafter(mid, 0.0f)), a) << a;
    ASSERT_EQ(float_to_half(std::nextafter(mid, 1e9f)), b) << a;
    ASSERT_EQ(float_to_half(mid), (a & 1) ? b : a) << a;
    ASSERT_EQ(float_to_half(-mid), ((a & 1) ? b : a) | 0x8000) << a;
  }
}

// ============================================================================= checkpoint

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/autorig_ckpt_XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    path_ = dir_ + "/model.ckpt";
    store_ = make_store(7);
    // Special values must survive bitwise.
    store_->values()[1] = -0.0f;
    store_->values()[2] = 1e-40f;  // float subnormal
    for (Index i = 0; i < store_->buffer_size(); ++i) store_->buffers()[i] = 0.25f * static_cast<float>(i + 1);
    auto opt = AdamOptimizer<float>::create(AdamConfig{}, store_->size());
    ASSERT_TRUE(opt.ok());
    opt_ = std::make_unique<AdamOptimizer<float>>(*std::move(opt));
    Rng rng(3);
    for (int s = 0; s < 2; ++s) {
      for (Index i = 0; i < store_->size(); ++i) store_->grads()[i] = static_cast<float>(rng.normal());
      ASSERT_TRUE(opt_->step(*store_).ok());
    }
    data_.model_config = {{"model", "tiny"}, {"embed", 8}, {"dropout", 0.5}};
    capture_model(*store_, data_);
    capture_optimizer(*opt_, data_);
    data_.epoch = 3;
    data_.global_step = 42;
    data_.rng = rng.state();
    data_.rng[0] = 0xffffffffffffffffull;  // the extremes of a u64 word
    data_.rng[1] = 0;
    data_.metrics = {{"loss", 0.5}, {"j2j", 0.0404}, {"history", {1, 2, 3}}};
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  static std::unique_ptr<ParamStore<float>> make_store(std::uint64_t seed, bool alt = false) {
    auto s = std::make_unique<ParamStore<float>>();
    s->add("backbone.conv1.weight", 8, 3, Init::kUniformFanIn, 3);
    s->add("backbone.bn1.weight", 8, 1, Init::kOne);
    s->add("backbone.bn1.bias", 8, 1, Init::kZero);
    s->add_buffer("backbone.bn1.running_mean", 8, 1, Init::kZero);
    s->add_buffer("backbone.bn1.running_var", 8, 1, Init::kOne);
    s->add(alt ? "mlp.1.weight" : "mlp.0.weight", 4, 8, Init::kUniformFanIn, 8);
    s->add("mlp.0.bias", 4, 1, Init::kUniformFanIn, 8);
    s->finalize(seed);
    return s;
  }

  std::string bytes(const std::string& p) const {
    std::ifstream f(p, std::ios::binary | std::ios::ate);
    std::string b(static_cast<std::size_t>(f.tellg()), '\0');
    f.seekg(0);
    f.read(b.data(), static_cast<std::streamsize>(b.size()));
    return b;
  }
  void write(const std::string& p, const std::string& b) const {
    std::ofstream f(p, std::ios::binary | std::ios::trunc);
    f.write(b.data(), static_cast<std::streamsize>(b.size()));
  }
  // Loads `b` written to a scratch file.
  absl::Status load_bytes(const std::string& b) const {
    // A new file each time: truncating and rewriting one makes ext4 flush it on close.
    const std::string p = dir_ + "/scratch.ckpt";
    std::filesystem::remove(p);
    write(p, b);
    return load_checkpoint(p).status();
  }
  static std::uint64_t header_len(const std::string& b) {
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(b[12 + i])) << (8 * i);
    return v;
  }
  static json header(const std::string& b) { return json::parse(b.substr(24, header_len(b))); }
  // The file with its header replaced by h, correctly re-CRC'd: a self-consistent liar.
  static std::string with_header(const std::string& b, const json& h) { return with_header(b, h.dump()); }
  static std::string with_header(const std::string& b, const std::string& hs) {
    std::string out = b.substr(0, 24) + hs + b.substr(24 + header_len(b));
    for (int i = 0; i < 8; ++i) out[12 + i] = static_cast<char>((hs.size() >> (8 * i)) & 0xff);
    uLong crc = crc32_z(0, reinterpret_cast<const Bytef*>(out.data() + 8), 12);
    crc = crc32_z(crc, reinterpret_cast<const Bytef*>(hs.data()), hs.size());
    for (int i = 0; i < 4; ++i) out[20 + i] = static_cast<char>((crc >> (8 * i)) & 0xff);
    return out;
  }

  std::string dir_, path_;
  std::unique_ptr<ParamStore<float>> store_;
  std::unique_ptr<AdamOptimizer<float>> opt_;
  CheckpointData data_;
};

void expect_error(const absl::Status& st, absl::StatusCode code, const std::string& substr,
                  const std::string& where = "") {
  EXPECT_EQ(st.code(), code) << where << ": " << st;
  EXPECT_NE(st.message().find(substr), std::string::npos) << where << ": " << st;
}

template <class T>
bool bitwise_equal(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

TEST_F(CheckpointTest, Float32RoundTripIsBitwise) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  auto got = load_checkpoint(path_);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->model_config, data_.model_config);
  EXPECT_EQ(got->metrics, data_.metrics);
  EXPECT_EQ(got->epoch, 3);
  EXPECT_EQ(got->global_step, 42);
  EXPECT_EQ(got->rng, data_.rng);
  EXPECT_EQ(got->param_storage, StorageDtype::kFloat32);
  ASSERT_EQ(got->params.size(), 5u);
  EXPECT_EQ(got->params[3].name, "mlp.0.weight");
  EXPECT_EQ(got->params[3].rows, 4);
  EXPECT_EQ(got->params[3].cols, 8);
  EXPECT_EQ(got->buffers[1].name, "backbone.bn1.running_var");
  EXPECT_TRUE(bitwise_equal(got->param_values, data_.param_values));
  EXPECT_TRUE(bitwise_equal(got->buffer_values, data_.buffer_values));
  EXPECT_EQ(got->optimizer.name, "adamw");
  EXPECT_EQ(got->optimizer.step, 2);
  EXPECT_EQ(got->optimizer.hyperparameters, data_.optimizer.hyperparameters);
  EXPECT_TRUE(bitwise_equal(got->optimizer.m, data_.optimizer.m));
  EXPECT_TRUE(bitwise_equal(got->optimizer.v, data_.optimizer.v));

  // Into a differently initialized model and optimizer.
  auto fresh = make_store(99);
  ASSERT_TRUE(restore_into(*got, *fresh).ok());
  EXPECT_EQ(std::memcmp(fresh->values(), store_->values(), sizeof(float) * store_->size()), 0);
  EXPECT_EQ(std::memcmp(fresh->buffers(), store_->buffers(), sizeof(float) * store_->buffer_size()), 0);
  auto opt = AdamOptimizer<float>::create(AdamConfig{}, fresh->size());
  ASSERT_TRUE(opt.ok());
  ASSERT_TRUE(restore_optimizer(*got, *fresh, *opt).ok());
  EXPECT_EQ(opt->step_count(), 2);
  EXPECT_TRUE(bitwise_equal(opt->m(), opt_->m()));
  EXPECT_TRUE(bitwise_equal(opt->v(), opt_->v()));

  // Atomic write: no temporary left behind; a second save replaces the file.
  data_.epoch = 4;
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  EXPECT_EQ(load_checkpoint(path_)->epoch, 4);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir_), {}), 1);
}

TEST_F(CheckpointTest, Float16StoresParamsWithinHalfPrecisionAndOmitsOptimizerState) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  const std::size_t f32_size = bytes(path_).size();
  data_.param_storage = StorageDtype::kFloat16;
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  EXPECT_LT(bytes(path_).size(), f32_size - 3 * 2 * data_.param_values.size());
  auto got = load_checkpoint(path_);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->param_storage, StorageDtype::kFloat16);
  EXPECT_EQ(header(bytes(path_))["params"][0]["dtype"], "float16");
  ASSERT_EQ(got->param_values.size(), data_.param_values.size());
  for (std::size_t i = 0; i < data_.param_values.size(); ++i) {
    const float x = data_.param_values[i];
    // Half a unit in the last place: 2^-11 relative for normals, 2^-25 absolute below.
    EXPECT_LE(std::fabs(got->param_values[i] - x), std::ldexp(std::fabs(x), -11) + 0x1p-25f) << i;
  }
  EXPECT_TRUE(bitwise_equal(got->buffer_values, data_.buffer_values));  // buffers stay float32
  EXPECT_EQ(got->optimizer.name, "adamw");
  EXPECT_EQ(got->optimizer.step, 2);
  EXPECT_TRUE(got->optimizer.m.empty());
  auto fresh = make_store(99);
  ASSERT_TRUE(restore_into(*got, *fresh).ok());
  auto opt = AdamOptimizer<float>::create(AdamConfig{}, fresh->size());
  ASSERT_TRUE(opt.ok());
  expect_error(restore_optimizer(*got, *fresh, *opt), absl::StatusCode::kFailedPrecondition,
               "no optimizer state (float16");
}

TEST_F(CheckpointTest, NoOptimizerAndNoBuffersRoundTrip) {
  ParamStore<float> s;
  s.add("w", 2, 2, Init::kNormal);
  s.finalize(1);
  CheckpointData d;
  capture_model(s, d);
  ASSERT_TRUE(save_checkpoint(path_, d).ok());
  auto got = load_checkpoint(path_);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_TRUE(got->optimizer.name.empty());
  EXPECT_TRUE(got->buffers.empty());
  EXPECT_TRUE(bitwise_equal(got->param_values, d.param_values));
}

TEST_F(CheckpointTest, SaveRejectsInvalidDataAndKeepsThePreviousFile) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  const std::string before = bytes(path_);
  CheckpointData bad = data_;
  bad.param_values.pop_back();
  expect_error(save_checkpoint(path_, bad), absl::StatusCode::kInvalidArgument, "values were given");
  bad = data_;
  bad.buffers[0].name = "backbone.bn1.weight";
  expect_error(save_checkpoint(path_, bad), absl::StatusCode::kInvalidArgument, "duplicate tensor name");
  bad = data_;
  bad.optimizer.v.pop_back();
  expect_error(save_checkpoint(path_, bad), absl::StatusCode::kInvalidArgument, "m and v differ");
  bad = data_;
  bad.metrics = json::array();
  expect_error(save_checkpoint(path_, bad), absl::StatusCode::kInvalidArgument, "metrics");
  bad = data_;
  bad.param_storage = StorageDtype::kFloat16;
  bad.param_values[5] = 1e5f;
  expect_error(save_checkpoint(path_, bad), absl::StatusCode::kInvalidArgument, "overflows float16");
  bad = data_;
  bad.metrics["note"] = std::string("\xff\xfe");  // invalid UTF-8
  expect_error(save_checkpoint(path_, bad), absl::StatusCode::kInvalidArgument, "cannot encode header");
  EXPECT_EQ(bytes(path_), before);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir_), {}), 1);
  expect_error(save_checkpoint(dir_ + "/no/such/dir/x.ckpt", data_), absl::StatusCode::kNotFound, "create");
}

TEST_F(CheckpointTest, MissingFileAndDirectory) {
  expect_error(load_checkpoint(dir_ + "/absent.ckpt").status(), absl::StatusCode::kNotFound, "absent.ckpt");
  expect_error(load_checkpoint(dir_).status(), absl::StatusCode::kInvalidArgument, "not a regular file");
}

TEST_F(CheckpointTest, TruncationAtEveryOffsetIsDataLoss) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  const std::string full = bytes(path_);
  ASSERT_TRUE(load_bytes(full).ok());
  for (std::size_t n = 0; n < full.size(); ++n)
    expect_error(load_bytes(full.substr(0, n)), absl::StatusCode::kDataLoss, "truncated",
                 "truncated to " + std::to_string(n));
  expect_error(load_bytes(full + '\0'), absl::StatusCode::kDataLoss, "1 trailing bytes");
}

TEST_F(CheckpointTest, FlippedBytesAreCaughtWhereverTheyAre) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  const std::string full = bytes(path_);
  const std::size_t hl = header_len(full);
  const auto flipped = [&](std::size_t at) {
    std::string b = full;
    b[at] = static_cast<char>(b[at] ^ 0x5a);
    return load_bytes(b);
  };
  for (std::size_t i = 0; i < 8; ++i)
    expect_error(flipped(i), absl::StatusCode::kInvalidArgument, "bad magic", "magic byte");
  for (std::size_t i = 8; i < 12; ++i)
    expect_error(flipped(i), absl::StatusCode::kUnimplemented, "format version", "version byte");
  for (std::size_t i = 12; i < 24 + hl; ++i) {  // length, CRC and every header byte
    const absl::Status st = flipped(i);
    EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss) << i << ": " << st;
    if (i >= 20) {
      EXPECT_NE(st.message().find("header CRC mismatch"), std::string::npos) << i << ": " << st;
    }
  }
  // Every data byte: the CRC error names its block.
  std::size_t off = 24 + hl;
  const json h = header(full);
  for (const json& b : h["blocks"]) {
    const std::size_t n = b["bytes"].get<std::size_t>();
    for (std::size_t i = off; i < off + n; ++i)
      expect_error(flipped(i), absl::StatusCode::kDataLoss,
                   "CRC mismatch in block \"" + b["name"].get<std::string>() + "\"", std::to_string(i));
    off += n;
  }
  EXPECT_EQ(off, full.size());
}

TEST_F(CheckpointTest, WrongMagicAndVersions) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  const std::string full = bytes(path_);
  expect_error(load_bytes("PK\x03\x04 a zip file, not a checkpoint"), absl::StatusCode::kInvalidArgument,
               "bad magic");
  expect_error(load_bytes("ARIG"), absl::StatusCode::kDataLoss, "truncated");  // a prefix of the magic
  std::string future = full;
  future[8] = 2;  // version 2: checked before the CRC, so the error says what it is
  expect_error(load_bytes(future), absl::StatusCode::kUnimplemented, "format version 2 is not supported");
  std::string zero = full;
  zero[8] = 0;
  expect_error(load_bytes(zero), absl::StatusCode::kUnimplemented, "format version 0");
}

TEST_F(CheckpointTest, LyingHeadersFailWithoutAbsurdAllocations) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  const std::string full = bytes(path_);
  const json h = header(full);
  ASSERT_TRUE(load_bytes(with_header(full, h)).ok());  // the helper itself is faithful

  json j;
  for (std::size_t b = 0; b < 4; ++b) {  // any block claiming 4 EiB (the sum must not wrap)
    j = h;
    j["blocks"][b]["count"] = 1ull << 60;
    j["blocks"][b]["bytes"] = 1ull << 62;
    expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss,
                 "truncated: the header announces more than", "block " + std::to_string(b));
  }
  j = h;
  j["blocks"][0]["count"] = 0x6000000000000000ull;  // × 4 wraps to 2^63 in 64 bits
  j["blocks"][0]["bytes"] = 0x8000000000000000ull;
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "bytes for");
  j = h;
  j["params"][0]["rows"] = 1ull << 62;
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "out of range");
  j = h;
  j["params"][0]["rows"] = 9;  // one element more than the block holds
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "more elements than their block");
  j = h;
  j["params"][0]["rows"] = 7;
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "params hold");
  j = h;
  j["params"][0]["rows"] = -8;
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "not a non-negative integer");
  j = h;
  j.erase("epoch");
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "lacks \"epoch\"");
  j = h;
  j["rng"][2] = "xyz";
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "rng[2]");
  j = h;
  j["params"][1]["name"] = h["params"][0]["name"];
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "duplicate tensor");
  j = h;
  j["optimizer"]["state"] = false;
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "moment blocks present");
  j = h;
  std::swap(j["blocks"][0], j["blocks"][1]);
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "expected \"params\"");
  j = h;
  j["blocks"][1]["dtype"] = "bfloat16";
  expect_error(load_bytes(with_header(full, j)), absl::StatusCode::kDataLoss, "unknown dtype");
  expect_error(load_bytes(with_header(full, json::array({1, 2}))), absl::StatusCode::kDataLoss,
               "not a JSON object");
  // A valid CRC over bytes that are not JSON at all.
  expect_error(load_bytes(with_header(full, std::string("{\"blocks\": [}"))), absl::StatusCode::kDataLoss,
               "not a JSON object");
}

// Header bytes mutated and re-CRC'd, so the mutations reach the JSON parser and the
// field checks: every result is either a clean error or a consistent checkpoint.
TEST_F(CheckpointTest, RandomHeaderMutationsFailCleanly) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  const std::string full = bytes(path_);
  const std::string hs = full.substr(24, header_len(full));
  const std::string digits_and_syntax = "0123456789-.e{}[]\":, ";
  Rng rng(11);
  int errors = 0;
  for (int it = 0; it < 300; ++it) {
    std::string m = hs;
    const int edits = 1 + static_cast<int>(rng.below(3));
    for (int e = 0; e < edits; ++e)
      m[rng.below(m.size())] = digits_and_syntax[rng.below(digits_and_syntax.size())];
    const std::string p = dir_ + "/scratch.ckpt";
    std::filesystem::remove(p);
    write(p, with_header(full, m));
    auto got = load_checkpoint(p);
    if (!got.ok()) {
      ++errors;
      EXPECT_EQ(got.status().code(), absl::StatusCode::kDataLoss) << got.status();
      continue;
    }
    std::size_t n = 0;
    for (const CheckpointTensor& t : got->params) n += static_cast<std::size_t>(t.size());
    EXPECT_EQ(n, got->param_values.size());
  }
  EXPECT_GT(errors, 200);
}

TEST_F(CheckpointTest, ArchitectureMismatchNamesTheFirstDifference) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  auto got = load_checkpoint(path_);
  ASSERT_TRUE(got.ok());

  auto renamed = make_store(1, /*alt=*/true);  // mlp.0.weight → mlp.1.weight
  const std::vector<float> before(renamed->values(), renamed->values() + renamed->size());
  expect_error(restore_into(*got, *renamed), absl::StatusCode::kFailedPrecondition,
               "model parameter \"mlp.1.weight\" (4x8) is missing from the checkpoint");
  EXPECT_EQ(std::vector<float>(renamed->values(), renamed->values() + renamed->size()), before);

  ParamStore<float> reshaped;  // conv1 transposed: same element count, different shape
  reshaped.add("backbone.conv1.weight", 3, 8, Init::kZero);
  reshaped.finalize(0);
  expect_error(restore_into(*got, reshaped), absl::StatusCode::kFailedPrecondition,
               "parameter \"backbone.conv1.weight\" is 3x8 in the model but 8x3 in the checkpoint");

  ParamStore<float> fewer;  // a subset of the checkpoint's tensors
  fewer.add("backbone.conv1.weight", 8, 3, Init::kZero);
  fewer.add("backbone.bn1.weight", 8, 1, Init::kOne);
  fewer.add("backbone.bn1.bias", 8, 1, Init::kZero);
  fewer.add("mlp.0.weight", 4, 8, Init::kZero);
  fewer.add_buffer("backbone.bn1.running_mean", 8, 1, Init::kZero);
  fewer.add_buffer("backbone.bn1.running_var", 8, 1, Init::kOne);
  fewer.finalize(0);
  expect_error(restore_into(*got, fewer), absl::StatusCode::kFailedPrecondition,
               "checkpoint parameter \"mlp.0.bias\" does not exist in the model");

  ParamStore<float> no_var;  // a buffer missing from the model
  no_var.add("backbone.conv1.weight", 8, 3, Init::kZero);
  no_var.add("backbone.bn1.weight", 8, 1, Init::kOne);
  no_var.add("backbone.bn1.bias", 8, 1, Init::kZero);
  no_var.add("mlp.0.weight", 4, 8, Init::kZero);
  no_var.add("mlp.0.bias", 4, 1, Init::kZero);
  no_var.add_buffer("backbone.bn1.running_mean", 8, 1, Init::kZero);
  no_var.finalize(0);
  expect_error(restore_into(*got, no_var), absl::StatusCode::kFailedPrecondition,
               "checkpoint buffer \"backbone.bn1.running_var\" does not exist in the model");

  auto opt = AdamOptimizer<float>::create(AdamConfig{AdamVariant::kAdam}, renamed->size());
  ASSERT_TRUE(opt.ok());
  expect_error(restore_optimizer(*got, *renamed, *opt), absl::StatusCode::kFailedPrecondition,
               "checkpoint optimizer is \"adamw\"");
}

TEST_F(CheckpointTest, TensorsAreMatchedByNameNotByRegistrationOrder) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  auto got = load_checkpoint(path_);
  ASSERT_TRUE(got.ok());
  ParamStore<float> s;  // same tensors, registered in another order
  const TensorId bias = s.add("mlp.0.bias", 4, 1, Init::kZero);
  s.add("mlp.0.weight", 4, 8, Init::kZero);
  s.add("backbone.bn1.bias", 8, 1, Init::kZero);
  s.add("backbone.bn1.weight", 8, 1, Init::kOne);
  const TensorId conv = s.add("backbone.conv1.weight", 8, 3, Init::kZero);
  s.add_buffer("backbone.bn1.running_var", 8, 1, Init::kOne);
  s.add_buffer("backbone.bn1.running_mean", 8, 1, Init::kZero);
  s.finalize(0);
  ASSERT_TRUE(restore_into(*got, s).ok());
  EXPECT_EQ(s.value(conv), store_->value(0));
  EXPECT_EQ(s.value(bias), store_->value(4));
  EXPECT_EQ(s.buffer(1), store_->buffer(0));
  auto opt = AdamOptimizer<float>::create(AdamConfig{}, s.size());
  ASSERT_TRUE(opt.ok());
  ASSERT_TRUE(restore_optimizer(*got, s, *opt).ok());
  // mlp.0.bias occupies [0, 4) here and [72, 76) in the original order
  EXPECT_EQ(opt->m()[0], opt_->m()[72]);
  EXPECT_EQ(opt->v()[3], opt_->v()[75]);
  EXPECT_NE(opt->m()[0], opt_->m()[0]);
}

TEST_F(CheckpointTest, WarmStartCopiesWhatMatchesAndKeepsTheRest) {
  ASSERT_TRUE(save_checkpoint(path_, data_).ok());
  auto got = load_checkpoint(path_);
  ASSERT_TRUE(got.ok());
  ParamStore<float> s;  // conv1 and bn1 match; mlp.0.weight has another shape; a new head
  const TensorId conv = s.add("backbone.conv1.weight", 8, 3, Init::kZero);
  s.add("backbone.bn1.weight", 8, 1, Init::kOne);
  s.add("backbone.bn1.bias", 8, 1, Init::kZero);
  const TensorId wide = s.add("mlp.0.weight", 5, 8, Init::kOne);
  const TensorId head = s.add("vote_head.3.weight", 2, 8, Init::kOne);
  s.add_buffer("backbone.bn1.running_mean", 8, 1, Init::kZero);
  s.finalize(0);
  auto report = restore_matching(*got, s);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->copied, (std::vector<std::string>{"backbone.conv1.weight", "backbone.bn1.weight",
                                                      "backbone.bn1.bias", "backbone.bn1.running_mean"}));
  EXPECT_EQ(report->kept, (std::vector<std::string>{"mlp.0.weight", "vote_head.3.weight"}));
  EXPECT_EQ(s.value(conv), store_->value(0));
  EXPECT_EQ(s.buffer(0), store_->buffer(0));
  EXPECT_TRUE((s.value(wide).array() == 1.0f).all());
  EXPECT_TRUE((s.value(head).array() == 1.0f).all());
}

}  // namespace
}  // namespace autorig::nn
