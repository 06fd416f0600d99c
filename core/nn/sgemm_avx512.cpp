#include "core/nn/sgemm_avx512.h"

#include <algorithm>
#include <limits>
#include <cstdlib>
#include <memory>
#include <new>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace autorig::nn {

#if defined(__AVX512F__)
namespace {

constexpr int kMr = 32;       // micro-tile rows: two zmm of C per column
constexpr int kNr = 12;       // micro-tile columns: 24 accumulators + 2 A + 1 B registers
constexpr Index kKc = 384;    // depth of a packed block: a B micro-panel (18 KiB) stays in L1
constexpr Index kMc = 256;    // rows of the packed A block (384 KiB, in the 1 MiB L2)
constexpr Index kNc = 3072;   // columns of the packed B panel (4.5 MiB, L3)
// A scratch C up to this depth is computed in one depth block, so no partial sum is stored
// (the B micro-panel, 24 KiB at 512, still fits L1).
constexpr Index kScratchKc = 512;
static_assert(kMc % kMr == 0 && kNc % kNr == 0);

// Per-thread packing buffers, 64-byte aligned, grown on demand and kept.
class PackBuffer {
 public:
  float* get(std::size_t floats) {
    if (floats > size_) {
      data_.reset(static_cast<float*>(::operator new(floats * sizeof(float), std::align_val_t{64})));
      size_ = floats;
    }
    return data_.get();
  }

 private:
  struct Free {
    void operator()(float* p) const { ::operator delete(p, std::align_val_t{64}); }
  };
  std::unique_ptr<float, Free> data_;
  std::size_t size_ = 0;
};

__mmask16 low_mask(Index count) {  // the lowest min(count, 16) lanes
  return count >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << std::max<Index>(count, 0)) - 1u);
}

// In-register transpose of 16 rows of 16 floats: r[i] lane j  →  r[j] lane i.
void transpose16(__m512 r[16]) {
  __m512 t[16];
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
  }
  for (int i = 0; i < 16; i += 4) {
    r[i] = _mm512_shuffle_ps(t[i], t[i + 2], 0x44);
    r[i + 1] = _mm512_shuffle_ps(t[i], t[i + 2], 0xEE);
    r[i + 2] = _mm512_shuffle_ps(t[i + 1], t[i + 3], 0x44);
    r[i + 3] = _mm512_shuffle_ps(t[i + 1], t[i + 3], 0xEE);
  }
  for (int i = 0; i < 4; ++i) {  // 128-bit lanes: first exchange pairs 4 apart
    t[i] = _mm512_shuffle_f32x4(r[i], r[i + 4], 0x88);
    t[i + 4] = _mm512_shuffle_f32x4(r[i], r[i + 4], 0xDD);
    t[i + 8] = _mm512_shuffle_f32x4(r[i + 8], r[i + 12], 0x88);
    t[i + 12] = _mm512_shuffle_f32x4(r[i + 8], r[i + 12], 0xDD);
  }
  for (int i = 0; i < 4; ++i) {
    r[i] = _mm512_shuffle_f32x4(t[i], t[i + 8], 0x88);
    r[i + 8] = _mm512_shuffle_f32x4(t[i], t[i + 8], 0xDD);
    r[i + 4] = _mm512_shuffle_f32x4(t[i + 4], t[i + 12], 0x88);
    r[i + 12] = _mm512_shuffle_f32x4(t[i + 4], t[i + 12], 0xDD);
  }
}

// Packs `rows` (≤ 16) strided vectors src + r·stride, each `len` (≤ 16) floats long, as
// len rows of `width` floats at dst (dst row p = element p of every vector); lanes past
// `rows` are zero.
void pack_transposed16(const float* src, Index stride, Index rows, Index len, float* dst,
                       Index dst_stride, __mmask16 store_mask) {
  __m512 r[16];
  const __mmask16 lm = low_mask(len);
  for (Index i = 0; i < 16; ++i)
    r[i] = i < rows ? _mm512_maskz_loadu_ps(lm, src + i * stride) : _mm512_setzero_ps();
  transpose16(r);
  for (Index p = 0; p < len; ++p) _mm512_mask_storeu_ps(dst + p * dst_stride, store_mask, r[p]);
}

// A block: rows [0, mc) × depth [0, kc) of op(A), from `a` already offset to (ic, pc).
// Layout: strips of kMr rows, each kc × kMr (row p = the strip's 32 values at depth p).
void pack_a(Op op, const float* a, Index lda, Index mc, Index kc, float* dst) {
  if (op == Op::kN) {  // column p of op(A) is contiguous: read it once, across the strips
    for (Index p = 0; p < kc; ++p) {
      const float* s = a + p * lda;
      _mm_prefetch(reinterpret_cast<const char*>(s + 4 * lda), _MM_HINT_T0);
      float* d = dst + p * kMr;
      for (Index i0 = 0; i0 < mc; i0 += kMr, d += kc * kMr) {
        const Index mr = std::min<Index>(kMr, mc - i0);
        _mm512_store_ps(d, _mm512_maskz_loadu_ps(low_mask(mr), s + i0));
        _mm512_store_ps(d + 16, _mm512_maskz_loadu_ps(low_mask(mr - 16), s + i0 + 16));
      }
    }
    return;
  }
  // op(A)(i, p) = a[p + i·lda]: transpose 16 × 16 tiles
  for (Index i0 = 0; i0 < mc; i0 += kMr, dst += kc * kMr) {
    const Index mr = std::min<Index>(kMr, mc - i0);
    for (Index p0 = 0; p0 < kc; p0 += 16) {
      const Index len = std::min<Index>(16, kc - p0);
      for (Index h = 0; h < kMr; h += 16)
        pack_transposed16(a + (i0 + h) * lda + p0, lda, std::clamp<Index>(mr - h, 0, 16), len,
                          dst + p0 * kMr + h, kMr, 0xFFFF);
    }
  }
}

// B panel: depth [0, kc) × columns [0, nc) of op(B), from `b` already offset to (pc, jc).
// Layout: strips of kNr columns, each kc × kNr (row p = the strip's 12 values at depth p).
void pack_b(Op op, const float* b, Index ldb, Index kc, Index nc, float* dst) {
  for (Index j0 = 0; j0 < nc; j0 += kNr, dst += kc * kNr) {
    const Index nr = std::min<Index>(kNr, nc - j0);
    if (op == Op::kT) {  // op(B)(p, j) = b[j + p·ldb]: row p of the strip is contiguous
      const __mmask16 m = low_mask(nr);
      for (Index p = 0; p < kc; ++p)
        _mm512_mask_storeu_ps(dst + p * kNr, 0x0FFF, _mm512_maskz_loadu_ps(m, b + j0 + p * ldb));
    } else {  // op(B)(p, j) = b[p + j·ldb]: transpose 12 columns × 16 depths at a time
      for (Index p0 = 0; p0 < kc; p0 += 16)
        pack_transposed16(b + j0 * ldb + p0, ldb, nr, std::min<Index>(16, kc - p0),
                          dst + p0 * kNr, kNr, 0x0FFF);
    }
  }
}

// Whether a strip's 12 columns, ld floats apart, start in enough distinct L1 sets (64 sets
// of 64-byte lines) that reading them in place does not evict itself: at most 6 in one set
// (a leading dimension of 1024 floats puts all 12 in one set: 1024³ loses 10 % in place).
bool columns_spread_in_l1(Index ld) {
  constexpr Index kSets = 64, kLine = 64, kMaxPerSet = 6;
  Index per_set[kSets] = {};
  for (Index j = 0; j < kNr; ++j)
    if (++per_set[(j * ld * Index(sizeof(float)) / kLine) % kSets] > kMaxPerSet) return false;
  return true;
}

// Where a micro-kernel reads its B strip: a packed strip (row p = 12 values), or B in
// place, which saves copying a B that is read once anyway: for op(B) = B its 12 columns
// (column j at b + j·ldb, contiguous in depth), for op(B) = Bᵀ its rows (depth p at
// b + p·ldb, 12 contiguous values).
struct PackedB {
  const float* p;
  float at(Index j) const { return p[j]; }
  void next() { p += kNr; }
  void prefetch_next_strip(Index) const {}
};
struct ColumnsB {
  const float *b0, *b4, *b8;  // columns 0, 4 and 8 of the strip at the current depth
  Index ld, ld3;
  float at(Index j) const {  // j is a constant after unrolling: base + {0,1,2,3}·ld
    const float* base = j < 4 ? b0 : j < 8 ? b4 : b8;
    const Index r = j % 4;
    return r == 0 ? base[0] : r == 1 ? base[ld] : r == 2 ? base[2 * ld] : base[ld3];
  }
  void next() { ++b0, ++b4, ++b8; }
  // Spread over the depth loop: one line of the next strip's columns (12 ld further on)
  // per step, 12 of each 16 steps, so the strip is in L1 when its turn comes.
  void prefetch_next_strip(Index p) const {
    const Index j = p & 15;
    if (j < kNr) _mm_prefetch(reinterpret_cast<const char*>(b0 + (kNr + j) * ld + 15 - j), _MM_HINT_T0);
  }
};

struct RowsB {
  const float* row;
  Index ld;
  float at(Index j) const { return row[j]; }
  void next() { row += ld; }
  void prefetch_next_strip(Index) const {
    _mm_prefetch(reinterpret_cast<const char*>(row + 8 * ld), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(row + 8 * ld + kNr - 1), _MM_HINT_T0);
  }
};

// How the tiles of a depth block are stored: C = alpha·Ã·B̃ + beta·C, then (last block
// only) act(C + shift), the shift given per tile.  One per block, passed by reference.
struct TileStore {
  float alpha, beta;
  bool beta_zero;  // C is written, never read
  bool finish;
  Activation act;
  bool store;      // false: the finished C is not written (a scratch C in one depth block)
  Index add_ld;    // of the residual added in the finish
};

// Where a tile's row maxima go (RowShiftAct::row_max): out is the tile's first row in
// column 0 of row_max; the tile's column 0 is in group `first`, and group first + 1 begins
// at its column `next` (past the tile when ≥ its width).  Computed once per column strip.
struct TileMax {
  float* out;   // nullptr: not wanted
  Index group;  // columns per maximum
  Index ld;
  Index first, next;
};

// r = act(scale·r + shift) for one zmm of a tile column (scale, shift: that zmm's 16 rows,
// masked; a scale of 1 makes the FMA exactly r + shift).
inline __m512 finish_vector(__m512 r, __m512 scale, __m512 shift, Activation act) {
  r = _mm512_fmadd_ps(r, scale, shift);
  if (act == Activation::kReLU) return _mm512_max_ps(r, _mm512_setzero_ps());
  if (act == Activation::kLeakyReLU)
    return _mm512_max_ps(r, _mm512_mul_ps(_mm512_set1_ps(float(kLeakySlope)), r));
  return r;
}

// C tile (mr ≤ 32 rows × nr ≤ 12 columns at c) stored as `st` says, from a packed A strip
// Ã and a B strip B̃ of depth kc.
// (The strip comes by reference and is copied field by field: passed by value, GCC moves it
// through a wide register, a store-to-load forwarding stall on every call.)
template <class BStrip>
void micro_kernel(Index kc, const float* __restrict ap, const BStrip& strip, float* c, Index ldc,
                  Index mr, Index nr, const TileStore& st, const float* scale, const float* shift,
                  const float* add, const TileMax& tm) {
  BStrip bs = strip;
  __m512 lo[kNr], hi[kNr];
#pragma GCC unroll 12
  for (int j = 0; j < kNr; ++j) {
    lo[j] = hi[j] = _mm512_setzero_ps();
    if (j < nr) {  // the tile's two lines per column, wanted at the end
      _mm_prefetch(reinterpret_cast<const char*>(c + j * ldc), _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(c + j * ldc + 16), _MM_HINT_T0);
      if (add != nullptr && st.finish) {
        _mm_prefetch(reinterpret_cast<const char*>(add + j * st.add_ld), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(add + j * st.add_ld + 16), _MM_HINT_T0);
      }
    }
  }
#pragma GCC unroll 2
  for (Index p = 0; p < kc; ++p) {
    const __m512 a0 = _mm512_load_ps(ap), a1 = _mm512_load_ps(ap + 16);
    _mm_prefetch(reinterpret_cast<const char*>(ap + 8 * kMr), _MM_HINT_T0);
#pragma GCC unroll 12
    for (int j = 0; j < kNr; ++j) {
      const __m512 bj = _mm512_set1_ps(bs.at(j));
      lo[j] = _mm512_fmadd_ps(a0, bj, lo[j]);
      hi[j] = _mm512_fmadd_ps(a1, bj, hi[j]);
    }
    bs.prefetch_next_strip(p);
    ap += kMr;
    bs.next();
  }
  const __mmask16 m0 = low_mask(mr), m1 = low_mask(mr - 16);
  const __m512 va = _mm512_set1_ps(st.alpha), vb = _mm512_set1_ps(st.beta);
  const bool finish = st.finish;
  __m512 s0 = _mm512_setzero_ps(), s1 = _mm512_setzero_ps();
  const bool want_max = finish && tm.out != nullptr;
  const __m512 neg_inf = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
  __m512 mx0 = neg_inf, mx1 = neg_inf;
  Index g = tm.first, next_group = tm.next;
  const auto flush_max = [&] {
    float* out = tm.out + g * tm.ld;
    _mm512_mask_storeu_ps(out, m0, _mm512_max_ps(mx0, _mm512_maskz_loadu_ps(m0, out)));
    _mm512_mask_storeu_ps(out + 16, m1, _mm512_max_ps(mx1, _mm512_maskz_loadu_ps(m1, out + 16)));
  };
  if (finish && shift != nullptr) {
    s0 = _mm512_maskz_loadu_ps(m0, shift);
    s1 = _mm512_maskz_loadu_ps(m1, shift + 16);
  }
  __m512 g0 = _mm512_set1_ps(1.0f), g1 = g0;
  if (finish && scale != nullptr) {
    g0 = _mm512_maskz_loadu_ps(m0, scale);
    g1 = _mm512_maskz_loadu_ps(m1, scale + 16);
  }
#pragma GCC unroll 12
  for (int j = 0; j < kNr; ++j) {
    if (j >= nr) break;
    float* cj = c + j * ldc;
    __m512 r0 = _mm512_mul_ps(va, lo[j]), r1 = _mm512_mul_ps(va, hi[j]);
    if (!st.beta_zero) {
      r0 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m0, cj), r0);
      r1 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m1, cj + 16), r1);
    }
    if (finish) {
      r0 = finish_vector(r0, g0, s0, st.act);
      r1 = finish_vector(r1, g1, s1, st.act);
      if (add != nullptr) {
        r0 = _mm512_add_ps(r0, _mm512_maskz_loadu_ps(m0, add + j * st.add_ld));
        r1 = _mm512_add_ps(r1, _mm512_maskz_loadu_ps(m1, add + j * st.add_ld + 16));
      }
    }
    if (st.store) {
      _mm512_mask_storeu_ps(cj, m0, r0);
      _mm512_mask_storeu_ps(cj + 16, m1, r1);
    }
    if (want_max) {
      if (j == next_group) {  // a group ends inside the tile
        flush_max();
        mx0 = mx1 = neg_inf;
        ++g;
        next_group += tm.group;
      }
      mx0 = _mm512_max_ps(mx0, r0);
      mx1 = _mm512_max_ps(mx1, r1);
    }
  }
  if (want_max) flush_max();
}

void scale_c(Index m, Index n, float beta, float* c, Index ldc) {
  for (Index j = 0; j < n; ++j) {
    float* cj = c + j * ldc;
    if (beta == 0.0f) std::fill(cj, cj + m, 0.0f);
    else for (Index i = 0; i < m; ++i) cj[i] *= beta;
  }
}

// The finish alone, for a product with nothing to add (k == 0 or alpha == 0).
void finish_c(Index m, Index n, const RowShiftAct<float>& f, float* c, Index ldc) {
  const Index group = f.max_group > 0 ? f.max_group : n;
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < m; ++i) {
      float& x = c[i + j * ldc];
      if (f.scale != nullptr) x *= f.scale[i];
      if (f.shift != nullptr) x += f.shift[i];
      if (f.act == Activation::kReLU) x = std::max(x, 0.0f);
      if (f.act == Activation::kLeakyReLU) x = std::max(x, float(kLeakySlope) * x);
      if (f.add != nullptr) x += f.add[i + j * f.add_ld];
      if (f.row_max != nullptr) {
        float& mx = f.row_max[i + (j / group) * f.max_ld];
        mx = std::max(mx, x);
      }
    }
}

}  // namespace

bool sgemm_avx512_available() { return true; }

void sgemm_avx512(Op op_a, Op op_b, Index m, Index n, Index k, float alpha, const float* a,
                  Index lda, const float* b, Index ldb, float beta, float* c, Index ldc,
                  const RowShiftAct<float>& finish) {
  if (m == 0 || n == 0) return;
  if (k == 0 || alpha == 0.0f) {
    if (beta != 1.0f) scale_c(m, n, beta, c, ldc);
    if (finish.active()) finish_c(m, n, finish, c, ldc);
    return;
  }
  // A scratch C that fits one depth block is never stored; B's panel then keeps its size.
  const bool store = !(finish.c_is_scratch && k <= kScratchKc);
  const Index kc_step = store ? kKc : k;
  const Index nc_step = store ? kNc : std::max<Index>(kNr, kNc * kKc / kc_step / kNr * kNr);
  const Index group = finish.max_group > 0 ? finish.max_group : n;
  thread_local PackBuffer a_buf, b_buf;
  const Index kc_max = std::min(k, kc_step);
  float* ap = a_buf.get(static_cast<std::size_t>(kc_max * kMc));
  float* bp = b_buf.get(static_cast<std::size_t>(kc_max * nc_step));
  // Where element (i, p) of op(A) and (p, j) of op(B) live.
  const auto a_at = [&](Index i, Index p) { return op_a == Op::kN ? a + i + p * lda : a + p + i * lda; };
  const auto b_at = [&](Index p, Index j) { return op_b == Op::kN ? b + p + j * ldb : b + j + p * ldb; };
  for (Index jc = 0; jc < n; jc += nc_step) {
    const Index nc = std::min(nc_step, n - jc);
    // Full 12-column strips of B are read in place when A is one block (so each strip is
    // read once), or when op(B) = B and its columns sit well in L1 (the packed panel would
    // be read once per A block too: packing is then a transposing pass for nothing; +8 %
    // on conv_fuse's 1024 × 16384 × 512).  The rest is packed.
    const Index direct = m <= kMc || (op_b == Op::kN && columns_spread_in_l1(ldb)) ? nc - nc % kNr : 0;
    for (Index pc = 0; pc < k; pc += kc_step) {
      const Index kc = std::min(kc_step, k - pc);
      const bool first = pc == 0, last = pc + kc == k;
      const TileStore st{alpha, first ? beta : 1.0f, first && beta == 0.0f,
                         last && finish.active(), finish.act, store, finish.add_ld};
      if (direct < nc) pack_b(op_b, b_at(pc, jc + direct), ldb, kc, nc - direct, bp);
      for (Index ic = 0; ic < m; ic += kMc) {
        const Index mc = std::min(kMc, m - ic);
        pack_a(op_a, a_at(ic, pc), lda, mc, kc, ap);
        for (Index jr = 0; jr < nc; jr += kNr) {
          float* cs = c + ic + (jc + jr) * ldc;
          const Index nr = std::min<Index>(kNr, nc - jr);
          const Index first_group = (jc + jr) / group, next_group = (first_group + 1) * group - (jc + jr);
          for (Index ir = 0; ir < mc; ir += kMr) {
            const float* as = ap + (ir / kMr) * kc * kMr;
            const Index mr = std::min<Index>(kMr, mc - ir);
            const float* b0 = b_at(pc, jc + jr);
            const float* shift = finish.shift != nullptr ? finish.shift + ic + ir : nullptr;
            const float* scale = finish.scale != nullptr ? finish.scale + ic + ir : nullptr;
            const float* add = finish.add != nullptr ? finish.add + ic + ir + (jc + jr) * finish.add_ld : nullptr;
            const TileMax tm{finish.row_max != nullptr ? finish.row_max + ic + ir : nullptr, group,
                             finish.max_ld, first_group, next_group};
            if (jr < direct && op_b == Op::kN) {
              const ColumnsB strip{b0, b0 + 4 * ldb, b0 + 8 * ldb, ldb, 3 * ldb};
              micro_kernel(kc, as, strip, cs + ir, ldc, mr, nr, st, scale, shift, add, tm);
            } else if (jr < direct) {
              const RowsB strip{b0, ldb};
              micro_kernel(kc, as, strip, cs + ir, ldc, mr, nr, st, scale, shift, add, tm);
            } else {
              const PackedB strip{bp + ((jr - direct) / kNr) * kc * kNr};
              micro_kernel(kc, as, strip, cs + ir, ldc, mr, nr, st, scale, shift, add, tm);
            }
          }
        }
      }
    }
  }
}

#else  // no AVX-512 in this build: gemm.cpp keeps Eigen's kernels

bool sgemm_avx512_available() { return false; }

void sgemm_avx512(Op, Op, Index, Index, Index, float, const float*, Index, const float*, Index,
                  float, float*, Index, const RowShiftAct<float>&) {
  std::abort();
}

#endif

}  // namespace autorig::nn
