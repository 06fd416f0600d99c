// x = exp(x − shift) elementwise on a column of n values, with the results added to `sum`:
// the inner pass of a softmax over a column-major block (shift: the row maxima, so every
// argument is ≤ 0).
//
// On AVX-512 the float version is Eigen's own polynomial (Cephes expf: the same constants,
// the same evaluation order) with 2ⁿ applied by vscalefps instead of Eigen's generic
// integer ldexp, and without the upper clamp an argument ≤ 0 never needs (15 instructions
// per 16 values).  Arguments below −104 give 0, as exp does in float; NaN stays NaN.
#pragma once

#include "core/nn/tensor.h"

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace autorig::nn {

#if defined(__AVX512F__)
namespace detail {

inline __m512 exp_nonpositive(__m512 x) {
  // max(−104, x) keeps a NaN x (the second operand is returned when either is NaN).
  x = _mm512_max_ps(_mm512_set1_ps(-104.0f), x);
  const __m512 m = _mm512_roundscale_ps(  // floor(x·log2 e + ½)
      _mm512_fmadd_ps(x, _mm512_set1_ps(1.44269504088896341f), _mm512_set1_ps(0.5f)),
      _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fmadd_ps(m, _mm512_set1_ps(-0.693359375f), x);  // x − m·ln 2, in two parts
  r = _mm512_fmadd_ps(m, _mm512_set1_ps(2.12194440e-4f), r);
  const __m512 r2 = _mm512_mul_ps(r, r);
  const __m512 r3 = _mm512_mul_ps(r2, r);
  __m512 y = _mm512_fmadd_ps(_mm512_set1_ps(1.9875691500e-4f), r, _mm512_set1_ps(1.3981999507e-3f));
  __m512 y1 = _mm512_fmadd_ps(_mm512_set1_ps(4.1665795894e-2f), r, _mm512_set1_ps(1.6666665459e-1f));
  const __m512 y2 = _mm512_add_ps(r, _mm512_set1_ps(1.0f));
  y = _mm512_fmadd_ps(y, r, _mm512_set1_ps(8.3334519073e-3f));
  y1 = _mm512_fmadd_ps(y1, r, _mm512_set1_ps(5.0000001201e-1f));
  y = _mm512_fmadd_ps(y, r3, y1);
  y = _mm512_fmadd_ps(y, r2, y2);
  return _mm512_scalef_ps(y, m);  // y · 2^m
}

}  // namespace detail

inline void exp_shifted_accumulate(float* x, const float* shift, float* sum, Index n) {
  Index i = 0;
  for (; i + 16 <= n; i += 16) {
    const __m512 e = detail::exp_nonpositive(_mm512_sub_ps(_mm512_loadu_ps(x + i), _mm512_loadu_ps(shift + i)));
    _mm512_storeu_ps(x + i, e);
    _mm512_storeu_ps(sum + i, _mm512_add_ps(_mm512_loadu_ps(sum + i), e));
  }
  if (i < n) {
    const __mmask16 k = static_cast<__mmask16>((1u << (n - i)) - 1);
    const __m512 e = detail::exp_nonpositive(
        _mm512_sub_ps(_mm512_maskz_loadu_ps(k, x + i), _mm512_maskz_loadu_ps(k, shift + i)));
    _mm512_mask_storeu_ps(x + i, k, e);
    _mm512_mask_storeu_ps(sum + i, k, _mm512_add_ps(_mm512_maskz_loadu_ps(k, sum + i), e));
  }
}
#endif

template <class T>
void exp_shifted_accumulate(T* x, const T* shift, T* sum, Index n) {
  Eigen::Map<Vec<T>> col(x, n);
  col = (col.array() - Eigen::Map<const Vec<T>>(shift, n).array()).exp().matrix();
  Eigen::Map<Vec<T>>(sum, n) += col;
}

}  // namespace autorig::nn
