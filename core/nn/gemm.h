// The GEMM path of the engine, split over the engine's thread pool by slabs of C.  Each
// slab runs a sequential kernel: for float in an AVX-512 build our own packed kernel
// (sgemm_avx512.h), otherwise (double, or a build without AVX-512 such as x86-64-v3)
// Eigen's sequential kernels with persistent packing buffers.  docs/engine.md has the measurements behind this choice.
//
//   C = alpha · op(A) · op(B) + beta · C      op(X) = X or Xᵀ
// A, B, C are column-major Eigen matrices or blocks of them (outer stride = leading dim).
#pragma once

#include "core/nn/activation.h"
#include "core/nn/tensor.h"

namespace autorig::nn {

class ThreadPool;
enum class Op { kN, kT };

// What runs a float slab: "avx512-packed-32x12" or "eigen-sequential" (for reports).
const char* float_gemm_kernel();

// A finish applied to every element of C after the product, by row i and column j:
//   c = act(scale[i]·c + shift[i]) + add(i, j)
// done by the thread that computed the slab, while it is in cache (a bias, or an inference
// BatchNorm's scale and shift, the activation that follows it, and a residual added after it).
// With row_max set, the row maxima of the finished C are also max-ed into row_max (the
// caller initializes it; a softmax over rows needs them before its exp pass):
//   max_group == 0: row_max[i] over all n columns (m values);
//   max_group  > 0: row_max[i + g·max_ld] over the columns [g·max_group, (g+1)·max_group)
//                   (m × n/max_group; a max over each sample's points).
// c_is_scratch says only row_max is wanted: C's contents afterwards are unspecified, and
// the AVX-512 kernel does not store C at all when the depth fits one block (k ≤ 512).
template <class T>
struct RowShiftAct {
  const T* shift = nullptr;  // m values; nullptr: no shift
  Activation act = Activation::kNone;
  T* row_max = nullptr;      // nullptr: not wanted
  Index max_group = 0;       // columns per maximum; 0: all n
  Index max_ld = 0;          // leading dimension of row_max when max_group > 0
  bool c_is_scratch = false;
  const T* add = nullptr;    // m × n, leading dimension add_ld; nullptr: nothing added
  Index add_ld = 0;
  const T* scale = nullptr;  // m values; nullptr: 1
  bool active() const {
    return shift != nullptr || act != Activation::kNone || row_max != nullptr || add != nullptr ||
           scale != nullptr;
  }
};

// pool == nullptr runs on the calling thread.
void gemm(ThreadPool* pool, Op op_a, Op op_b, Index m, Index n, Index k, float alpha,
          const float* a, Index lda, const float* b, Index ldb, float beta, float* c, Index ldc,
          const RowShiftAct<float>& finish = {});
void gemm(ThreadPool* pool, Op op_a, Op op_b, Index m, Index n, Index k, double alpha,
          const double* a, Index lda, const double* b, Index ldb, double beta, double* c,
          Index ldc, const RowShiftAct<double>& finish = {});

// c = alpha · op(a) · op(b) + beta · c  on Eigen operands.  c must already have its shape
// when beta != 0; otherwise it is resized (a no-op when the shape is unchanged).
template <class A, class B, class C>
void matmul(ThreadPool* pool, Op op_a, const A& a, Op op_b, const B& b, C& c,
            typename C::Scalar alpha = 1, typename C::Scalar beta = 0,
            const RowShiftAct<typename C::Scalar>& finish = {}) {
  const Index m = op_a == Op::kN ? a.rows() : a.cols();
  const Index k = op_a == Op::kN ? a.cols() : a.rows();
  const Index n = op_b == Op::kN ? b.cols() : b.rows();
  if (beta == 0) c.resize(m, n);
  gemm(pool, op_a, op_b, m, n, k, alpha, a.data(), a.outerStride(), b.data(), b.outerStride(),
       beta, c.data(), c.outerStride(), finish);
}

}  // namespace autorig::nn
