// rig-bench: latency, throughput and steady-state heap allocations of one model call.
//
//   rig-bench --model NAME --mode infer|train --batch B --points N
//             [--iters K] [--min-iters M] [--max-seconds S] [--warmup W] [--threads T]
//             [--seed S] [--trace-allocs N] [--json]
//   rig-bench --sgemm M N K [--sgemm-impl eigen|engine] [--iters K] [--max-seconds S]
//             [--threads T] [--json]
//   rig-bench --flops --model NAME --mode infer|train --batch B --points N [--json]
//
// One call: infer = forward(Mode::kInfer); train = zero_grad + forward(Mode::kTrain) +
// the gradient of mean((out − target)²) + backward + one Adam step on the parameter
// buffer.  Timed iterations run until K (default 30) are done, or until at least M
// (default 3) are done and S seconds (default 10) have passed.  --threads (default: the
// hardware threads) sets the engine's GEMM pool (nn::set_compute_threads), Eigen's and,
// in an OpenMP build, OpenMP's.  Output: one JSON line (docs/performance.md).
#include "bench/alloc_count.h"
#include "bench/flops.h"
#include "bench/fma_peak.h"
#include "core/models/model.h"
#include "core/nn/optimizer.h"

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#if __has_include("core/nn/gemm.h")
#include "core/nn/gemm.h"  // the engine's GEMM path
#include "core/nn/thread_pool.h"
#define RIG_BENCH_HAS_ENGINE_GEMM 1
#endif
#ifdef _OPENMP
#include <omp.h>
#endif

#include <execinfo.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

// OpenBLAS's identification, when OpenBLAS is linked (weak: null otherwise).  The core
// type follows OPENBLAS_CORETYPE when set (docs/performance.md).
extern "C" {
__attribute__((weak)) char* openblas_get_corename();
__attribute__((weak)) char* openblas_get_config();
}

#ifdef RIG_BENCH_HAS_ENGINE_GEMM
autorig::nn::ThreadPool& engine_pool(int threads = 1);
#endif

namespace {

using autorig::bench::AllocSnapshot;
using autorig::models::ModelConfig;
using autorig::models::ModelKind;
using autorig::nn::Index;
using autorig::nn::Mode;
using Matf = autorig::nn::Mat<float>;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string model;
  std::string mode = "infer";
  long batch = 1;
  long points = 1024;
  long fuse = 0;  // 0: the full-size default; the served skeleton networks use 512
  int iters = 30;
  int min_iters = 3;
  double max_seconds = 10.0;
  int warmup = 2;
  int threads = 0;  // 0: hardware cores
  std::uint64_t seed = 1;
  bool json = false;
  bool flops_only = false;
  int trace_allocs = 0;
  // trace_allocs: backtraces of the first N allocations of one steady-state call
  bool fma_peak = false;
  bool sgemm = false;
  std::string sgemm_impl = "eigen";  // eigen: c.noalias() = a * b; engine: nn::gemm
  long m = 0, n = 0, k = 0;
};

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr,
               "rig-bench: %s\n"
               "usage: rig-bench --model NAME --mode infer|train --batch B --points N [--fuse F]\n"
               "                 [--iters K] [--min-iters M] [--max-seconds S] [--warmup W]\n"
               "                 [--threads T] [--seed S] [--trace-allocs N] [--json]\n"
               "       rig-bench --sgemm M N K [--sgemm-impl eigen|engine] [--iters K]\n"
               "                 [--max-seconds S] [--threads T] [--json]\n"
               "       rig-bench --flops --model NAME --mode MODE --batch B --points N\n"
               "       rig-bench --fma-peak [--threads T] [--json]\n",
               why.c_str());
  std::exit(2);
}

long parse_long(const char* s, const char* flag, long min) {
  char* end = nullptr;
  const long v = std::strtol(s, &end, 10);
  if (end == s || *end != '\0' || v < min) usage(std::string("bad value for ") + flag + ": " + s);
  return v;
}

double parse_double(const char* s, const char* flag) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || !(v >= 0)) usage(std::string("bad value for ") + flag + ": " + s);
  return v;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&](const char* flag) -> const char* {
      if (i + 1 >= argc) usage(std::string("missing value for ") + flag);
      return argv[++i];
    };
    if (a == "--model") o.model = next("--model");
    else if (a == "--mode") o.mode = next("--mode");
    else if (a == "--batch") o.batch = parse_long(next("--batch"), "--batch", 1);
    else if (a == "--points") o.points = parse_long(next("--points"), "--points", 1);
    else if (a == "--fuse") o.fuse = parse_long(next("--fuse"), "--fuse", 1);
    else if (a == "--iters") o.iters = static_cast<int>(parse_long(next("--iters"), "--iters", 1));
    else if (a == "--min-iters")
      o.min_iters = static_cast<int>(parse_long(next("--min-iters"), "--min-iters", 1));
    else if (a == "--max-seconds") o.max_seconds = parse_double(next("--max-seconds"), a.c_str());
    else if (a == "--warmup")
      o.warmup = static_cast<int>(parse_long(next("--warmup"), "--warmup", 0));
    else if (a == "--threads")
      o.threads = static_cast<int>(parse_long(next("--threads"), "--threads", 1));
    else if (a == "--seed") o.seed = static_cast<std::uint64_t>(parse_long(next("--seed"), "--seed", 0));
    else if (a == "--json") o.json = true;
    else if (a == "--trace-allocs")
      o.trace_allocs = static_cast<int>(parse_long(next("--trace-allocs"), a.c_str(), 1));
    else if (a == "--flops") o.flops_only = true;
    else if (a == "--fma-peak") o.fma_peak = true;
    else if (a == "--sgemm") {
      o.sgemm = true;
      o.m = parse_long(next("--sgemm M"), "--sgemm M", 1);
      o.n = parse_long(next("--sgemm N"), "--sgemm N", 1);
      o.k = parse_long(next("--sgemm K"), "--sgemm K", 1);
    } else if (a == "--sgemm-impl") {
      o.sgemm_impl = next("--sgemm-impl");
      if (o.sgemm_impl != "eigen" && o.sgemm_impl != "engine")
        usage("--sgemm-impl must be eigen or engine");
    } else if (a == "--help" || a == "-h") usage("help");
    else usage("unknown argument " + a);
  }
  if (o.min_iters > o.iters) o.min_iters = o.iters;
  if (!o.sgemm && !o.fma_peak) {
    if (o.model.empty()) usage("--model is required");
    if (o.mode != "infer" && o.mode != "train") usage("--mode must be infer or train");
  }
  return o;
}

int hardware_cores() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

// Linear interpolation between order statistics (numpy's default percentile).
double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  if (v.empty()) return 0;
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

// Runs `call` warmup times, then the timed iterations; returns per-call ms and the
// allocation counts over the timed iterations only (steady state).
// Process start (first use, from main): setup_ms = time to the first timed iteration, so
// a profiler can skip construction and warm-up (perf record -D).
Clock::time_point process_start() {
  static const Clock::time_point t = Clock::now();
  return t;
}
double g_setup_ms = 0;

template <class F>
std::vector<double> measure(const Options& o, F&& call, AllocSnapshot* allocs) {
  for (int i = 0; i < o.warmup; ++i) call();
  g_setup_ms = std::chrono::duration<double, std::milli>(Clock::now() - process_start()).count();
  std::vector<double> ms;
  ms.reserve(static_cast<std::size_t>(o.iters));  // no allocation inside the timed loop
  const auto start = Clock::now();
  const AllocSnapshot before = AllocSnapshot::now();
  for (int i = 0; i < o.iters; ++i) {
    const auto t0 = Clock::now();
    call();
    const auto t1 = Clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    const double elapsed = std::chrono::duration<double>(t1 - start).count();
    if (i + 1 >= o.min_iters && elapsed >= o.max_seconds) break;
  }
  *allocs = AllocSnapshot::now() - before;
  return ms;
}

// --trace-allocs: backtraces (to stderr) of the first N allocations of one more call made
// after the timed ones.  Symbol names need the executable's symbols exported (-rdynamic,
// ENABLE_EXPORTS in bench/CMakeLists.txt); pipe through c++filt.
std::atomic<int> g_trace_left{0};
std::atomic<int> g_trace_seen{0};

void trace_hook(std::size_t bytes) {
  if (g_trace_left.fetch_sub(1, std::memory_order_relaxed) <= 0) return;
  void* frames[32];
  const int n = backtrace(frames, 32);
  char line[96];
  const int len = std::snprintf(line, sizeof line, "--- allocation %d: %zu bytes\n",
                                g_trace_seen.fetch_add(1) + 1, bytes);
  if (len > 0) (void)!write(2, line, static_cast<std::size_t>(len));
  backtrace_symbols_fd(frames, n, 2);
}

template <class F>
void trace_allocations(int count, F&& call) {
  void* warm[4];
  (void)backtrace(warm, 4);  // loads libgcc_s before the hook is installed
  g_trace_left.store(count);
  const AllocSnapshot before = AllocSnapshot::now();
  rig_set_alloc_hook(&trace_hook);
  call();
  rig_set_alloc_hook(nullptr);
  const AllocSnapshot d = AllocSnapshot::now() - before;
  std::fprintf(stderr, "--- traced call: %llu allocations, %llu bytes\n",
               static_cast<unsigned long long>(d.allocs), static_cast<unsigned long long>(d.bytes));
}

void fill_uniform(Matf& m, std::mt19937_64& gen) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = u(gen);
}

void emit(const Options& o, const nlohmann::json& j) {
  if (o.json) {
    std::cout << j.dump() << std::endl;
  } else {
    for (const auto& [key, value] : j.items()) std::cout << key << ": " << value.dump() << "\n";
  }
}

// Which kernels and thread pools ran: Eigen's SIMD set, its thread count, the GEMM
// library's core type and pool size.
void add_env(nlohmann::json& j) {
  j["eigen_simd"] = Eigen::SimdInstructionSetsInUse();
  j["eigen_threads"] = Eigen::nbThreads();
#ifdef _OPENMP
  j["openmp"] = true;
#else
  j["openmp"] = false;
#endif
#ifdef RIG_BENCH_HAS_ENGINE_GEMM
  j["gemm"] = std::string(autorig::nn::float_gemm_kernel()) + "+engine-pool";
  j["gemm_threads"] = engine_pool().threads();
#else
  j["gemm"] = "eigen";
#endif
  if (openblas_get_corename != nullptr) j["openblas_core"] = openblas_get_corename();
  if (openblas_get_config != nullptr) j["openblas_config"] = openblas_get_config();
  const char* coretype = std::getenv("OPENBLAS_CORETYPE");
  j["env_OPENBLAS_CORETYPE"] = coretype != nullptr ? coretype : "";
}

void add_stats(nlohmann::json& j, const std::vector<double>& ms, const AllocSnapshot& a) {
  const auto iters = static_cast<double>(ms.size());
  j["median_ms"] = percentile(ms, 0.5);
  j["p10_ms"] = percentile(ms, 0.1);
  j["p90_ms"] = percentile(ms, 0.9);
  j["min_ms"] = *std::min_element(ms.begin(), ms.end());
  j["iters"] = ms.size();
  j["setup_ms"] = g_setup_ms;
  j["heap_allocs_per_call"] = static_cast<double>(a.allocs) / iters;
  j["heap_new_per_call"] = static_cast<double>(a.news) / iters;
  j["heap_frees_per_call"] = static_cast<double>(a.frees) / iters;
  j["heap_bytes_per_call"] = static_cast<double>(a.bytes) / iters;
}


int run_sgemm(const Options& o, int threads) {
  std::mt19937_64 gen(o.seed);
  Matf a(o.m, o.k), b(o.k, o.n), c(o.m, o.n);
  fill_uniform(a, gen);
  fill_uniform(b, gen);
  AllocSnapshot allocs;
  Options opt = o;
  opt.warmup = std::max(o.warmup, 1);
  std::vector<double> ms;
  if (o.sgemm_impl == "eigen") {
    ms = measure(opt, [&] { c.noalias() = a * b; }, &allocs);
  } else {
#ifdef RIG_BENCH_HAS_ENGINE_GEMM
    ms = measure(
        opt,
        [&] {
          autorig::nn::gemm(&engine_pool(), autorig::nn::Op::kN, autorig::nn::Op::kN, o.m, o.n, o.k, 1.0f,
                            a.data(), o.m, b.data(), o.k, 0.0f, c.data(), o.m);
        },
        &allocs);
#else
    usage("--sgemm-impl engine: this core has no nn::gemm (core/nn/gemm.h)");
#endif
  }
  const double flop = 2.0 * static_cast<double>(o.m) * static_cast<double>(o.n) *
                      static_cast<double>(o.k);
  nlohmann::json j;
  j["probe"] = "sgemm";
  j["impl"] = o.sgemm_impl;
  j["m"] = o.m;
  j["n"] = o.n;
  j["k"] = o.k;
  j["threads"] = threads;
  add_env(j);
  j["gflop"] = flop * 1e-9;
  add_stats(j, ms, allocs);
  j["gflops_achieved"] = flop * 1e-9 / (j["median_ms"].get<double>() * 1e-3);
  j["checksum"] = static_cast<double>(c.sum());
  emit(o, j);
  return 0;
}

// The register-only FMA ceiling on the engine's pool (bench/fma_peak.h).
int run_fma_peak(const Options& o, int threads) {
  const autorig::bench::FmaPeak peak = autorig::bench::measure_fma_peak(engine_pool(), 5);
  nlohmann::json j;
  j["probe"] = "fma_peak";
  j["threads"] = threads;
  j["lanes"] = peak.lanes;
  j["gflops_achieved"] = peak.gflops;
  emit(o, j);
  return 0;
}

int run_model(const Options& o, int threads) {
  ModelConfig config;  // full-size defaults
  config.model = o.model;
  if (o.fuse > 0) config.fuse = static_cast<int>(o.fuse);
  const ModelKind kind = autorig::models::model_kind(o.model);  // throws on unknown names
  const bool train = o.mode == "train";
  if (o.points < config.npoint1)
    usage("--points must be >= npoint1 (" + std::to_string(config.npoint1) + ")");

  const auto terms = autorig::bench::flop_terms(config, o.batch, o.points);
  const double flop = autorig::bench::total_flops(terms, train);
  if (o.flops_only) {
    nlohmann::json j;
    j["model"] = o.model;
    j["mode"] = o.mode;
    j["batch"] = o.batch;
    j["points"] = o.points;
    j["gflop"] = flop * 1e-9;
    nlohmann::json layers = nlohmann::json::array();
    for (const auto& t : terms)
      layers.push_back({{"layer", t.layer}, {"gflop", (train ? t.train : t.forward) * 1e-9}});
    j["layers"] = layers;
    emit(o, j);
    return 0;
  }

  const Index batch = o.batch, n = o.points, nj = config.num_joints;
  std::mt19937_64 gen(o.seed);
  Matf points(3, batch * n), joints(3, batch * nj);
  fill_uniform(points, gen);
  fill_uniform(joints, gen);

  std::unique_ptr<autorig::models::SkeletonModel<float>> skeleton;
  std::unique_ptr<autorig::models::SkinModel<float>> skin;
  autorig::nn::ParamStore<float>* params = nullptr;
  if (kind == ModelKind::kSkeleton) {
    skeleton = autorig::models::make_skeleton_model<float>(config);
    params = &skeleton->params();
  } else {
    skin = autorig::models::make_skin_model<float>(config);
    params = &skin->params();
  }
#ifdef RIG_BENCH_HAS_ENGINE_GEMM
  params->set_pool(&engine_pool());
#endif
  auto forward = [&](Mode mode) -> const Matf& {
    return skeleton ? skeleton->forward(points, batch, mode)
                    : skin->forward(points, joints, batch, mode);
  };

  // MSE-like upstream gradient: d/dout mean((out − target)²) = 2 (out − target) / size.
  Matf target, dout;
  {
    const Matf& out = forward(Mode::kInfer);
    target.resize(out.rows(), out.cols());
    fill_uniform(target, gen);
    if (!skeleton) target = (target.array() + 1.0f) * 0.5f / static_cast<float>(nj);
    dout.resize(out.rows(), out.cols());
  }

  autorig::nn::AdamConfig adam_cfg;
  adam_cfg.variant = autorig::nn::AdamVariant::kAdam;  // torch.optim.Adam defaults
  adam_cfg.weight_decay = 0.0;
  auto adam = autorig::nn::AdamOptimizer<float>::create(adam_cfg, params->size());
  if (!adam.ok()) {
    std::fprintf(stderr, "rig-bench: %s\n", std::string(adam.status().message()).c_str());
    return 1;
  }

  auto infer_call = [&] {
    const Matf& out = forward(Mode::kInfer);
    asm volatile("" : : "r"(out.data()) : "memory");
  };
  auto train_call = [&] {
    params->zero_grad();
    const Matf& out = forward(Mode::kTrain);
    dout = (out - target) * (2.0f / static_cast<float>(out.size()));
    if (skeleton) skeleton->backward(dout);
    else skin->backward(dout);
    const absl::Status s = adam->step(*params);
    if (!s.ok()) {
      std::fprintf(stderr, "rig-bench: adam step: %s\n", std::string(s.message()).c_str());
      std::exit(1);
    }
  };

  AllocSnapshot allocs;
  const std::vector<double> ms =
      train ? measure(o, train_call, &allocs) : measure(o, infer_call, &allocs);
  if (o.trace_allocs > 0) {
    if (train) trace_allocations(o.trace_allocs, train_call);
    else trace_allocations(o.trace_allocs, infer_call);
  }

  nlohmann::json j;
  j["impl"] = "autorig";
  j["model"] = o.model;
  j["mode"] = o.mode;
  j["batch"] = o.batch;
  j["points"] = o.points;
  j["fuse"] = config.fuse;
  j["threads"] = threads;
  add_stats(j, ms, allocs);
  j["warmup"] = o.warmup;
  j["gflop"] = flop * 1e-9;
  j["gflops_achieved"] = flop * 1e-9 / (j["median_ms"].get<double>() * 1e-3);
  j["params"] = params->size();
  add_env(j);
  emit(o, j);
  return 0;
}

}  // namespace

#ifdef RIG_BENCH_HAS_ENGINE_GEMM
// The process's one compute pool, created in main with --threads threads.
autorig::nn::ThreadPool& engine_pool(int threads) {
  static autorig::nn::ThreadPool pool(threads);
  return pool;
}
#endif

int main(int argc, char** argv) {
  (void)process_start();
  const Options o = parse(argc, argv);
  const int threads = o.threads > 0 ? o.threads : hardware_cores();
#ifdef _OPENMP
  omp_set_num_threads(threads);
#endif
  Eigen::setNbThreads(threads);  // a no-op when Eigen is built without OpenMP
#ifdef RIG_BENCH_HAS_ENGINE_GEMM
  engine_pool(threads);
#endif
  try {
    if (o.fma_peak) return run_fma_peak(o, threads);
    return o.sgemm ? run_sgemm(o, threads) : run_model(o, threads);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rig-bench: %s\n", e.what());
    return 1;
  }
}
