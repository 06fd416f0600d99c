#include "core/nn/gemm.h"

#include "core/nn/sgemm_avx512.h"
#include "core/nn/thread_pool.h"

#include <Eigen/Core>

#include <stdexcept>
#include <type_traits>
#include <vector>

namespace autorig::nn {
namespace {

// Eigen's sequential GEMM kernel with packing buffers that outlive the call: Eigen's
// public product allocates them on every call.  One per thread (a cache, not state:
// results do not depend on it).
template <class T>
class PersistentBlocking : public Eigen::internal::level3_blocking<T, T> {
 public:
  void prepare(Index m, Index n, Index k) {
    this->m_mc = m;
    this->m_nc = n;
    this->m_kc = k;
    Eigen::internal::computeProductBlockingSizes<T, T, 1, Index>(this->m_kc, this->m_mc, this->m_nc, Index{1});
    grow(a_, this->m_kc * this->m_mc);
    grow(b_, this->m_kc * this->m_nc);
    this->m_blockA = a_.data();
    this->m_blockB = b_.data();
  }

 private:
  static void grow(std::vector<T, Eigen::aligned_allocator<T>>& v, Index n) {
    if (static_cast<Index>(v.size()) < n) v.resize(static_cast<std::size_t>(n));
  }
  std::vector<T, Eigen::aligned_allocator<T>> a_, b_;
};

template <class T>
PersistentBlocking<T>& blocking() {
  thread_local PersistentBlocking<T> b;
  return b;
}

// c (m × n, ldc) += alpha · op(a) · op(b), sequential.
template <class T, int LhsOrder, int RhsOrder>
void kernel(Index m, Index n, Index k, T alpha, const T* a, Index lda, const T* b, Index ldb, T* c,
            Index ldc) {
  auto& blk = blocking<T>();
  blk.prepare(m, n, k);
  Eigen::internal::general_matrix_matrix_product<Index, T, LhsOrder, false, T, RhsOrder, false,
                                                 Eigen::ColMajor, 1>::run(m, n, k, a, lda, b, ldb,
                                                                          c, 1, ldc, alpha, blk,
                                                                          nullptr);
}

template <class T>
void eigen_sequential(Op op_a, Op op_b, Index m, Index n, Index k, T alpha, const T* a, Index lda,
                      const T* b, Index ldb, T beta, T* c, Index ldc) {
  // beta: Eigen's kernel accumulates, so scale (or clear) C first.
  if (beta != T(1)) {
    for (Index j = 0; j < n; ++j) {
      Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, 1>> col(c + j * ldc, m);
      if (beta == T(0)) col.setZero(); else col *= beta;
    }
  }
  if (k == 0 || alpha == T(0)) return;
  // op(X) = Xᵀ of a column-major X is a row-major view of the same memory.
  constexpr int C = Eigen::ColMajor, R = Eigen::RowMajor;
  if (op_a == Op::kN && op_b == Op::kN) kernel<T, C, C>(m, n, k, alpha, a, lda, b, ldb, c, ldc);
  else if (op_a == Op::kN) kernel<T, C, R>(m, n, k, alpha, a, lda, b, ldb, c, ldc);
  else if (op_b == Op::kN) kernel<T, R, C>(m, n, k, alpha, a, lda, b, ldb, c, ldc);
  else kernel<T, R, R>(m, n, k, alpha, a, lda, b, ldb, c, ldc);
}

// c = act(c + shift) on an m × n slab (the finish of the Eigen path).
template <class T>
void finish_slab(const RowShiftAct<T>& f, Index m, Index n, T* c, Index ldc) {
  Eigen::Map<Mat<T>, 0, Eigen::OuterStride<>> y(c, m, n, Eigen::OuterStride<>(ldc));
  if (f.scale != nullptr) y = Eigen::Map<const Vec<T>>(f.scale, m).asDiagonal() * y;
  if (f.shift != nullptr) y.colwise() += Eigen::Map<const Vec<T>>(f.shift, m);
  if (f.act == Activation::kReLU) y = y.cwiseMax(T(0));
  if (f.act == Activation::kLeakyReLU) y = y.cwiseMax(T(kLeakySlope) * y);
  if (f.add != nullptr) y += Eigen::Map<const Mat<T>, 0, Eigen::OuterStride<>>(f.add, m, n, Eigen::OuterStride<>(f.add_ld));
  if (f.row_max != nullptr) {
    const Index group = f.max_group > 0 ? f.max_group : n;
    for (Index j = 0; j < n; ++j) {
      Eigen::Map<Vec<T>> mx(f.row_max + (j / group) * f.max_ld, m);
      mx = mx.cwiseMax(y.col(j));
    }
  }
}

template <class T>
void sequential(Op op_a, Op op_b, Index m, Index n, Index k, T alpha, const T* a, Index lda,
                const T* b, Index ldb, T beta, T* c, Index ldc, const RowShiftAct<T>& finish) {
  if constexpr (std::is_same_v<T, float>) {
    if (sgemm_avx512_available()) {
      sgemm_avx512(op_a, op_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc, finish);
      return;
    }
  }
  eigen_sequential(op_a, op_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
  if (finish.active()) finish_slab(finish, m, n, c, ldc);
}

// Below this much work a second thread costs more than it saves.
constexpr double kParallelFlops = 2e6;

template <class T>
void gemm_impl(ThreadPool* pool, Op op_a, Op op_b, Index m, Index n, Index k, T alpha, const T* a,
               Index lda, const T* b, Index ldb, T beta, T* c, Index ldc,
               const RowShiftAct<T>& finish) {
  if (m < 0 || n < 0 || k < 0) throw std::invalid_argument("gemm: negative dimension");
  if (finish.max_group > 0 && (finish.row_max == nullptr || n % finish.max_group != 0 || finish.max_ld < m))
    throw std::invalid_argument("gemm: grouped row maxima need row_max, n a multiple of max_group and max_ld >= m");
  if (finish.c_is_scratch && finish.row_max == nullptr)
    throw std::invalid_argument("gemm: a scratch C needs row_max, the only output");
  if (finish.add != nullptr && finish.add_ld < m) throw std::invalid_argument("gemm: add_ld < m");
  if (m == 0 || n == 0) return;
  const int threads = pool ? pool->threads() : 1;
  if (threads == 1 || 2.0 * double(m) * double(n) * double(k) < kParallelFlops ||
      ThreadPool::inside_task()) {
    sequential(op_a, op_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc, finish);
    return;
  }
  // Split C into column slabs (or row slabs when C is tall and narrow); each thread runs
  // the sequential kernel on its slab, so the split never changes what a slab computes.
  // (Row maxima want whole rows, or whole groups of columns, in one slab.)
  const Index groups = finish.max_group > 0 ? n / finish.max_group : 1;
  const bool by_columns = finish.row_max == nullptr ? n >= m || n >= 64 * threads : groups >= threads;
  const Index extent = by_columns ? n : m;
  const Index unit = finish.max_group > 0 && by_columns ? finish.max_group : 1;  // slab edges fall on it
  const Index step = ((extent / unit + threads - 1) / threads) * unit;
  pool->run(threads, [&](int t) {
    const Index lo = t * step, hi = std::min(extent, lo + step);
    if (lo >= hi) return;
    if (by_columns) {
      const T* bs = op_b == Op::kN ? b + lo * ldb : b + lo;
      RowShiftAct<T> cols = finish;
      if (cols.row_max != nullptr) cols.row_max += (lo / unit) * cols.max_ld;
      if (cols.add != nullptr) cols.add += lo * cols.add_ld;
      sequential(op_a, op_b, m, hi - lo, k, alpha, a, lda, bs, ldb, beta, c + lo * ldc, ldc, cols);
    } else {
      const T* as = op_a == Op::kN ? a + lo : a + lo * lda;
      RowShiftAct<T> rows = finish;
      if (rows.shift != nullptr) rows.shift += lo;
      if (rows.scale != nullptr) rows.scale += lo;
      if (rows.row_max != nullptr) rows.row_max += lo;
      if (rows.add != nullptr) rows.add += lo;
      sequential(op_a, op_b, hi - lo, n, k, alpha, as, lda, b, ldb, beta, c + lo, ldc, rows);
    }
  });
}

}  // namespace

const char* float_gemm_kernel() {
  return sgemm_avx512_available() ? "avx512-packed-32x12" : "eigen-sequential";
}

void gemm(ThreadPool* pool, Op op_a, Op op_b, Index m, Index n, Index k, float alpha,
          const float* a, Index lda, const float* b, Index ldb, float beta, float* c, Index ldc,
          const RowShiftAct<float>& finish) {
  gemm_impl<float>(pool, op_a, op_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc, finish);
}

void gemm(ThreadPool* pool, Op op_a, Op op_b, Index m, Index n, Index k, double alpha,
          const double* a, Index lda, const double* b, Index ldb, double beta, double* c,
          Index ldc, const RowShiftAct<double>& finish) {
  gemm_impl<double>(pool, op_a, op_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc, finish);
}

}  // namespace autorig::nn
