// The machine's multiply-add ceiling: a register-only loop of independent FMAs (16 vector
// accumulators, as wide as the build's vectorization allows), one per thread of the engine's
// pool.  The GEMM's and the models' GFLOP/s are fractions of it.
#pragma once

#include "core/nn/thread_pool.h"

namespace autorig::bench {

struct FmaPeak {
  double gflops = 0;  // median over the runs, all threads together
  int lanes = 0;      // floats per vector FMA in this build
};

FmaPeak measure_fma_peak(nn::ThreadPool& pool, int runs);

}  // namespace autorig::bench
