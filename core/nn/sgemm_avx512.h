// The engine's float GEMM kernel on AVX-512: BLIS-style blocking (a B panel of KC × NC,
// an A block of MC × KC, both packed) around a 32 × 12 register-blocked micro-kernel
// (24 zmm accumulators).  docs/engine.md has the measurements behind it.
//
//   C (m × n, column-major, ldc) = alpha · op(A) · op(B) + beta · C
//
// Each element of C sums its k terms in the same order whatever m, n or the caller's split
// of C, so splitting C between threads changes no bit.  beta == 0 never reads C (BLAS
// semantics: NaN in C does not leak).  Sequential; the packing buffers are per thread and
// outlive the call (a cache: results do not depend on them).
#pragma once

#include "core/nn/gemm.h"

namespace autorig::nn {

// True when this build carries the kernel (compiled with AVX-512F).
bool sgemm_avx512_available();

// `finish` (gemm.h) is applied to each tile as it is stored for the last time.
void sgemm_avx512(Op op_a, Op op_b, Index m, Index n, Index k, float alpha, const float* a,
                  Index lda, const float* b, Index ldb, float beta, float* c, Index ldc,
                  const RowShiftAct<float>& finish = {});

}  // namespace autorig::nn
