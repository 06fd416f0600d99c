#include "bench/fma_peak.h"

#include <algorithm>
#include <chrono>
#include <vector>

#if defined(__AVX512F__) || defined(__FMA__)
#include <immintrin.h>
#endif

namespace autorig::bench {
namespace {

constexpr long kSteps = 20'000'000;  // per thread and run: ~0.1 s at 3 GHz
constexpr int kAccumulators = 16;    // more than FMA latency × FMA ports: the loop is throughput-bound

#if defined(__AVX512F__)
using V = __m512;
constexpr int kLanes = 16;
V fma(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
V splat(float x) { return _mm512_set1_ps(x); }
float first(V v) { return _mm512_cvtss_f32(v); }
#elif defined(__FMA__)
using V = __m256;
constexpr int kLanes = 8;
V fma(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
V splat(float x) { return _mm256_set1_ps(x); }
float first(V v) { return _mm256_cvtss_f32(v); }
#else
using V = float;
constexpr int kLanes = 1;
V fma(V a, V b, V c) { return a * b + c; }
V splat(float x) { return x; }
float first(V v) { return v; }
#endif

// Returns a value the loop's results feed, so the compiler keeps it.
float fma_loop(long steps) {
  V acc[kAccumulators];
  for (int i = 0; i < kAccumulators; ++i) acc[i] = splat(1e-3f * static_cast<float>(i));
  const V b = splat(0.999f), c = splat(1e-4f);
  for (long s = 0; s < steps; ++s) {
#pragma GCC unroll 16
    for (int i = 0; i < kAccumulators; ++i) acc[i] = fma(acc[i], b, c);
  }
  float sum = 0;
  for (int i = 0; i < kAccumulators; ++i) sum += first(acc[i]);
  return sum;
}

}  // namespace

FmaPeak measure_fma_peak(nn::ThreadPool& pool, int runs) {
  const int threads = pool.threads();
  std::vector<float> sink(static_cast<std::size_t>(threads));
  std::vector<double> gflops;
  for (int r = 0; r < runs; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    pool.run(threads, [&](int t) { sink[static_cast<std::size_t>(t)] = fma_loop(kSteps); });
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    gflops.push_back(2.0 * kLanes * kAccumulators * static_cast<double>(kSteps) * threads / s * 1e-9);
  }
  std::sort(gflops.begin(), gflops.end());
  volatile float keep = sink[0];
  (void)keep;
  return {gflops[gflops.size() / 2], kLanes};
}

}  // namespace autorig::bench
