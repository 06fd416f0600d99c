// x = 2^(x − shift) elementwise on a column of n values, with the results added to `sum`:
// the inner pass of a softmax over a column-major block whose logits were scaled by log2 e
// (so exp(z − max z) = 2^(x − max x), x = z·log2 e; shift: the row maxima, every argument ≤ 0).
//
// On AVX-512 the float version is 2^m · p(f), m = round(x), f = x − m ∈ [−½, ½] (exact), p a
// degree-5 polynomial fitted for relative error with p(0) = 1 (≤ 1.8e-7 in float), 2^m applied
// by vscalefps: 10 instructions per 16 values, against 15 for Cephes' expf with its two-part
// range reduction, which a base-2 argument does not need.  Arguments below −127 give 2^−127·p
// (a subnormal, 0 for a softmax); NaN stays NaN.
#pragma once

#include "core/nn/tensor.h"

#include <numbers>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace autorig::nn {

#if defined(__AVX512F__)
namespace detail {

inline __m512 exp2_nonpositive(__m512 x) {
  // max(−127, x) keeps a NaN x (the second operand is returned when either is NaN).
  x = _mm512_max_ps(_mm512_set1_ps(-127.0f), x);
  const __m512 m = _mm512_roundscale_ps(x, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m512 f = _mm512_sub_ps(x, m);
  __m512 p = _mm512_fmadd_ps(_mm512_set1_ps(1.3264697045e-3f), f, _mm512_set1_ps(9.6715055406e-3f));
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(5.5507335812e-2f));
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(2.4022242427e-1f));
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(6.9314700365e-1f));
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(1.0f));
  return _mm512_scalef_ps(p, m);  // p · 2^m
}

}  // namespace detail

inline void exp2_shifted_accumulate(float* x, const float* shift, float* sum, Index n) {
  Index i = 0;
  for (; i + 16 <= n; i += 16) {
    const __m512 e = detail::exp2_nonpositive(_mm512_sub_ps(_mm512_loadu_ps(x + i), _mm512_loadu_ps(shift + i)));
    _mm512_storeu_ps(x + i, e);
    _mm512_storeu_ps(sum + i, _mm512_add_ps(_mm512_loadu_ps(sum + i), e));
  }
  if (i < n) {
    const __mmask16 k = static_cast<__mmask16>((1u << (n - i)) - 1);
    const __m512 e = detail::exp2_nonpositive(
        _mm512_sub_ps(_mm512_maskz_loadu_ps(k, x + i), _mm512_maskz_loadu_ps(k, shift + i)));
    _mm512_mask_storeu_ps(x + i, k, e);
    _mm512_mask_storeu_ps(sum + i, k, _mm512_add_ps(_mm512_maskz_loadu_ps(k, sum + i), e));
  }
}
#endif

template <class T>
void exp2_shifted_accumulate(T* x, const T* shift, T* sum, Index n) {
  Eigen::Map<Vec<T>> col(x, n);
  col = ((col.array() - Eigen::Map<const Vec<T>>(shift, n).array()) * std::numbers::ln2_v<T>).exp().matrix();
  Eigen::Map<Vec<T>>(sum, n) += col;
}

}  // namespace autorig::nn
