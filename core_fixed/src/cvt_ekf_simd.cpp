// AVX-512 kernels of the fixed CVT EKF (ebike/fixed/cvt/ekf_simd.hpp), x86-64 only: compiled
// with target("avx512f,avx512cd,avx512vl") on the baseline ISA and called only where the CPU has them. Each is
// the same integer arithmetic as its generic twin in cvt_ekf.cpp, lane by lane, so the
// results are bit-identical (tests/cvt/ekf_simd_test.cpp). docs/cvt-estimator.md "Vector
// kernels (x86-64)".
#include "ebike/fixed/cvt/ekf_simd.hpp"

#if EBIKE_FIXED_EKF_SIMD

// GCC 12's avx512fintrin.h starts several intrinsics from _mm512_undefined_epi32(), which
// -Wuninitialized reports at every inlined use (GCC PR 105593, fixed in GCC 13): off for this
// file only, where no variable of ours is read uninitialised by construction (every vector is
// loaded or set before use).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>

#include <cstddef>

// avx512f, avx512cd for vplzcntq and avx512vl for the 256- and 128-bit forms of the 64-bit
// operations (simd_supported() checks all three).
#define EBIKE_AVX512 __attribute__((target("avx512f,avx512cd,avx512vl")))
#define EBIKE_AVX512_INLINE \
  __attribute__((target("avx512f,avx512cd,avx512vl"), always_inline)) inline

namespace ebike::fixed::cvt::detail {
namespace {

constexpr std::int64_t kMax = 0x7FFFFFFFFFFFFFFFLL;

// kCovScale as int64 lanes (groups 0 and 1).
alignas(64) constexpr std::array<std::array<std::int64_t, 8>, 2> kCovScale64{
    {{kCovScale[0], kCovScale[1], kCovScale[2], kCovScale[3], kCovScale[4], kCovScale[5],
      kCovScale[6], kCovScale[7]},
     {kCovScale[8], kCovScale[9], 0, 0, 0, 0, 0, 0}}};

// Ten int64 columns as lanes 0..7 (mask 0xFF) and 8..9 (mask 0x03).
constexpr __mmask8 kLanes[2] = {0xFF, 0x03};

// Lane group g of a 10-word row: 64 bytes, and 16 bytes for group 1 (a 64-byte access there
// would span the next row). Stores are whole groups, never masked: a masked store cannot
// forward to a later load of the same bytes, which then waits for it to commit (measured: 100
// ns per rank-two update with masked stores, 56 with whole ones).
EBIKE_AVX512_INLINE __m512i load_group(const std::int64_t* row, std::size_t g, __mmask8 lanes) {
  if (g == 0) return _mm512_maskz_loadu_epi64(lanes, row);
  return _mm512_maskz_mov_epi64(
      lanes, _mm512_zextsi128_si512(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + 8))));
}
EBIKE_AVX512_INLINE void store_group(std::int64_t* row, std::size_t g, __m512i v) {
  if (g == 0) {
    _mm512_storeu_si512(row, v);
  } else {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(row + 8), _mm512_castsi512_si128(v));
  }
}

// sub(a, b) of cvt_ekf.cpp per lane: the wrapped difference, +-kMax where it overflowed (kMax
// when b < 0), and -2^63 raised to -kMax (the symmetric range).
EBIKE_AVX512_INLINE __m512i sat_sub(__m512i a, __m512i b) {
  const __m512i r = _mm512_sub_epi64(a, b);
  // (a ^ b) & (a ^ r): negative exactly where the subtraction overflowed (0x18: (A ^ B) & (A ^ C)
  // with A = a, B = b, C = r as vpternlogq's operands: truth-table bits 3 and 4).
  const __mmask8 ovf =
      _mm512_cmplt_epi64_mask(_mm512_ternarylogic_epi64(a, b, r, 0x18), _mm512_setzero_si512());
  // The saturated value: kMax where b < 0, else -2^63, which the max below raises to -kMax.
  const __m512i sat = _mm512_xor_si512(_mm512_srai_epi64(b, 63), _mm512_set1_epi64(-kMax - 1));
  return _mm512_max_epi64(_mm512_mask_blend_epi64(ovf, r, sat), _mm512_set1_epi64(-kMax));
}

// mul_s32 of cvt_ekf.cpp for a shift in [33, 64] per lane (its first branch): a = ah 2^32 + al,
// lo = al m (al unsigned: vpmuludq gives al (m mod 2^32), which is al m + al 2^32 for m < 0),
// hi = ah m + (lo >> 32), result (hi + 2^(k-1)) >> k with k = shift - 32 (broadcast).
EBIKE_AVX512_INLINE __m512i mul_s32_right(__m512i a, __m512i m, bool m_negative, __m128i k,
                                          __m512i half_k) {
  __m512i lo = _mm512_mul_epu32(a, m);
  if (m_negative) lo = _mm512_sub_epi64(lo, _mm512_slli_epi64(a, 32));
  const __m512i hi =
      _mm512_add_epi64(_mm512_mul_epi32(_mm512_srli_epi64(a, 32), m), _mm512_srai_epi64(lo, 32));
  return _mm512_sra_epi64(_mm512_add_epi64(hi, half_k), k);
}

// |a| bounded by a power of two: a ^ (a >> 63), ORed into mag (as propagate_rank4).
EBIKE_AVX512_INLINE __m512i or_mag(__m512i mag, __m512i a) {
  return _mm512_or_si512(mag, _mm512_xor_si512(a, _mm512_srai_epi64(a, 63)));
}

struct Mult {
  __m512i m;
  bool negative;
  __m128i k;
  __m512i half_k;
};
EBIKE_AVX512_INLINE Mult mult(const FEntry& f) {
  const int k = f.shift - 32;  // in [1, 32]: the caller checked shift in [33, 64]
  return Mult{_mm512_set1_epi64(f.m), f.m < 0, _mm_cvtsi64_si128(k),
              _mm512_set1_epi64(std::int64_t{1} << (k - 1))};
}

}  // namespace

bool simd_supported() noexcept {
  // The CPU model is filled by libgcc's constructor; a filter built before it runs (a static
  // initialiser elsewhere) would otherwise read zeros and take the generic path.
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") != 0 && __builtin_cpu_supports("avx512cd") != 0 &&
         __builtin_cpu_supports("avx512vl") != 0;
}

// Joseph operands in registers: lane group g holds states 8 g .. 8 g + 7 (8, 9 in group 1).
struct Ops {
  __m512i um[2], us[2], uh[2], zm[2], zs[2], zh[2], k[2];
};

namespace {

// Per-width forms of the row operations of rank2() (zmm, ymm, xmm; the narrow ones need
// avx512vl for the 64-bit shifts, abs and masks).
// (Overloads on a like-typed argument, not templates: GCC warns that a vector type's
// attributes are dropped as a template argument.)
EBIKE_AVX512_INLINE __m512i loadu(const std::int64_t* p, __m512i) { return _mm512_loadu_si512(p); }
EBIKE_AVX512_INLINE __m256i loadu(const std::int64_t* p, __m256i) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}
EBIKE_AVX512_INLINE __m128i loadu(const std::int64_t* p, __m128i) {
  return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
}
EBIKE_AVX512_INLINE void storeu(std::int64_t* p, __m512i v) { _mm512_storeu_si512(p, v); }
EBIKE_AVX512_INLINE void storeu(std::int64_t* p, __m256i v) {
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v);
}
EBIKE_AVX512_INLINE void storeu(std::int64_t* p, __m128i v) {
  _mm_storeu_si128(reinterpret_cast<__m128i*>(p), v);
}
EBIKE_AVX512_INLINE __m512i mul32(__m512i a, __m512i b) { return _mm512_mul_epi32(a, b); }
EBIKE_AVX512_INLINE __m256i mul32(__m256i a, __m256i b) { return _mm256_mul_epi32(a, b); }
EBIKE_AVX512_INLINE __m128i mul32(__m128i a, __m128i b) { return _mm_mul_epi32(a, b); }
EBIKE_AVX512_INLINE __m512i add64(__m512i a, __m512i b) { return _mm512_add_epi64(a, b); }
EBIKE_AVX512_INLINE __m256i add64(__m256i a, __m256i b) { return _mm256_add_epi64(a, b); }
EBIKE_AVX512_INLINE __m128i add64(__m128i a, __m128i b) { return _mm_add_epi64(a, b); }
EBIKE_AVX512_INLINE __m512i sub64(__m512i a, __m512i b) { return _mm512_sub_epi64(a, b); }
EBIKE_AVX512_INLINE __m256i sub64(__m256i a, __m256i b) { return _mm256_sub_epi64(a, b); }
EBIKE_AVX512_INLINE __m128i sub64(__m128i a, __m128i b) { return _mm_sub_epi64(a, b); }
EBIKE_AVX512_INLINE __m512i srav64(__m512i a, __m512i s) { return _mm512_srav_epi64(a, s); }
EBIKE_AVX512_INLINE __m256i srav64(__m256i a, __m256i s) { return _mm256_srav_epi64(a, s); }
EBIKE_AVX512_INLINE __m128i srav64(__m128i a, __m128i s) { return _mm_srav_epi64(a, s); }
EBIKE_AVX512_INLINE __m512i abs64(__m512i a) { return _mm512_abs_epi64(a); }
EBIKE_AVX512_INLINE __m256i abs64(__m256i a) { return _mm256_abs_epi64(a); }
EBIKE_AVX512_INLINE __m128i abs64(__m128i a) { return _mm_abs_epi64(a); }
EBIKE_AVX512_INLINE __m512i mask_mov64(__m512i a, __mmask8 m, __m512i b) {
  return _mm512_mask_mov_epi64(a, m, b);
}
EBIKE_AVX512_INLINE __m256i mask_mov64(__m256i a, __mmask8 m, __m256i b) {
  return _mm256_mask_mov_epi64(a, m, b);
}
EBIKE_AVX512_INLINE __m128i mask_mov64(__m128i a, __mmask8 m, __m128i b) {
  return _mm_mask_mov_epi64(a, m, b);
}
EBIKE_AVX512_INLINE __m512i mask_or64(__m512i a, __mmask8 m, __m512i b) {
  return _mm512_mask_or_epi64(a, m, a, b);
}
EBIKE_AVX512_INLINE __m256i mask_or64(__m256i a, __mmask8 m, __m256i b) {
  return _mm256_mask_or_epi64(a, m, a, b);
}
EBIKE_AVX512_INLINE __m128i mask_or64(__m128i a, __mmask8 m, __m128i b) {
  return _mm_mask_or_epi64(a, m, a, b);
}
// sat_sub() at the narrow widths (the same three steps).
EBIKE_AVX512_INLINE __m256i sat_sub(__m256i a, __m256i b) {
  const __m256i r = _mm256_sub_epi64(a, b);
  const __mmask8 ovf =
      _mm256_cmplt_epi64_mask(_mm256_ternarylogic_epi64(a, b, r, 0x18), _mm256_setzero_si256());
  const __m256i sat = _mm256_xor_si256(_mm256_srai_epi64(b, 63), _mm256_set1_epi64x(-kMax - 1));
  return _mm256_max_epi64(_mm256_mask_blend_epi64(ovf, r, sat), _mm256_set1_epi64x(-kMax));
}
EBIKE_AVX512_INLINE __m128i sat_sub(__m128i a, __m128i b) {
  const __m128i r = _mm_sub_epi64(a, b);
  const __mmask8 ovf =
      _mm_cmplt_epi64_mask(_mm_ternarylogic_epi64(a, b, r, 0x18), _mm_setzero_si128());
  const __m128i sat = _mm_xor_si128(_mm_srai_epi64(b, 63), _mm_set1_epi64x(-kMax - 1));
  return _mm_max_epi64(_mm_mask_blend_epi64(ovf, r, sat), _mm_set1_epi64x(-kMax));
}

// Four operands of one window of rank2() per width: the row's broadcasts um_r, uh_r, us_r, K_r,
// or the columns' K_c, zm_c, zh_c, zs_c (lane l: column first + l).
struct Quad512 {
  __m512i a, b, c, d;
};
struct Quad256 {
  __m256i a, b, c, d;
};
struct Quad128 {
  __m128i a, b, c, d;
};

// One window of row r: dst points at P~_r,first, lanes marks the columns c >= r. The lanes c <
// r get their loaded value back (a whole store: see load_group()).
template <bool kSaturate, typename Q>
EBIKE_AVX512_INLINE void row_window(std::int64_t* dst, const Q& row, const Q& col, __mmask8 lanes,
                                    decltype(Q::a)& mag) {
  const auto t1 = srav64(add64(mul32(row.a, col.a), row.b), row.c);
  const auto t2 = srav64(add64(mul32(col.b, row.d), col.c), col.d);
  const auto old = loadu(dst, mag);
  const auto d = add64(t1, t2);
  const auto v = kSaturate ? sat_sub(old, d) : sub64(old, d);
  mag = mask_or64(mag, lanes, abs64(v));  // |v| <= kMax
  storeu(dst, mask_mov64(old, lanes, v));
}

}  // namespace

// Row r of the upper triangle, lanes c >= r: P~_rc -= ((um_r K_c + uh_r) >> us_r) + ((zm_c K_r +
// zh_c) >> zs_c), i.e. one broadcast and one per-lane operand in each product. Each entry is
// read and written once, as in the generic kernel, so the results are its values; the lower
// triangle is not touched. kSaturate = false where the caller proved that no difference
// overflows (joseph_core()): the plain difference is then sub()'s value. Returns the
// OR of |P~_rc| over the new upper triangle (a bound of the same bit length as its largest
// entry, for the next update's proof).
// Each row is covered by windows that fit its 10 - r upper entries: rows 0, 1 by columns 0..7
// (zmm) and 8, 9 (xmm), rows 2..5 by columns 2..9 (zmm), rows 6..9 by columns 6..9 (ymm).
// Zen 4 runs a 512-bit operation as two 256-bit halves, so this is 18 half-width passes per
// update where two full lane groups per row took 36; the column operands are realigned once
// per update (valignq).
template <bool kSaturate>
EBIKE_AVX512_INLINE __m512i rank2(EkfMatrix& p, const Ops& o) {
  // The row operands once in memory: a broadcast from memory is a load, where one from a
  // register (vpermq) takes a shuffle per operand and row (4 x 10 per update).
  // Not value-initialised: the stores below write all of it, and the zeroing (rep stos) cost
  // 3 % of the kernel (perf).
  alignas(64) std::array<std::array<std::int64_t, 16>, 4> row;
  for (std::size_t g = 0; g < 2; ++g) {
    _mm512_store_si512(row[0].data() + 8 * g, o.um[g]);
    _mm512_store_si512(row[1].data() + 8 * g, o.uh[g]);
    _mm512_store_si512(row[2].data() + 8 * g, o.us[g]);
    _mm512_store_si512(row[3].data() + 8 * g, o.k[g]);
  }
  const Quad512 c0{o.k[0], o.zm[0], o.zh[0], o.zs[0]};
  const Quad128 c8{_mm512_castsi512_si128(o.k[1]), _mm512_castsi512_si128(o.zm[1]),
                   _mm512_castsi512_si128(o.zh[1]), _mm512_castsi512_si128(o.zs[1])};
  const Quad512 c2{_mm512_alignr_epi64(o.k[1], o.k[0], 2), _mm512_alignr_epi64(o.zm[1], o.zm[0], 2),
                   _mm512_alignr_epi64(o.zh[1], o.zh[0], 2),
                   _mm512_alignr_epi64(o.zs[1], o.zs[0], 2)};
  const Quad256 c6{_mm512_castsi512_si256(_mm512_alignr_epi64(o.k[1], o.k[0], 6)),
                   _mm512_castsi512_si256(_mm512_alignr_epi64(o.zm[1], o.zm[0], 6)),
                   _mm512_castsi512_si256(_mm512_alignr_epi64(o.zh[1], o.zh[0], 6)),
                   _mm512_castsi512_si256(_mm512_alignr_epi64(o.zs[1], o.zs[0], 6))};
  __m512i mag = _mm512_setzero_si512();
  __m256i mag6 = _mm256_setzero_si256();
  __m128i mag8 = _mm_setzero_si128();
  for (std::size_t r = 0; r < 6; ++r) {
    const Quad512 rb{_mm512_set1_epi64(row[0][r]), _mm512_set1_epi64(row[1][r]),
                     _mm512_set1_epi64(row[2][r]), _mm512_set1_epi64(row[3][r])};
    if (r < 2) {
      row_window<kSaturate>(p[r].data(), rb, c0, static_cast<__mmask8>(0xFFU << r), mag);
      const Quad128 rb8{_mm512_castsi512_si128(rb.a), _mm512_castsi512_si128(rb.b),
                        _mm512_castsi512_si128(rb.c), _mm512_castsi512_si128(rb.d)};
      row_window<kSaturate>(p[r].data() + 8, rb8, c8, 0x03, mag8);
    } else {
      row_window<kSaturate>(p[r].data() + 2, rb, c2, static_cast<__mmask8>(0xFFU << (r - 2)), mag);
    }
  }
  for (std::size_t r = 6; r < kEkfStates; ++r) {
    const Quad256 rb{_mm256_set1_epi64x(row[0][r]), _mm256_set1_epi64x(row[1][r]),
                     _mm256_set1_epi64x(row[2][r]), _mm256_set1_epi64x(row[3][r])};
    row_window<kSaturate>(p[r].data() + 6, rb, c6, static_cast<__mmask8>((0xFU << (r - 6)) & 0xFU),
                          mag6);
  }
  return _mm512_or_si512(
      mag, _mm512_zextsi256_si512(_mm256_or_si256(mag6, _mm256_zextsi128_si256(mag8))));
}

EBIKE_AVX512 void joseph_rank2_avx512(EkfMatrix& p, const JosephOperands& o) noexcept {
  Ops v;  // every member loaded below (as row in rank2())
  for (std::size_t g = 0; g < 2; ++g) {
    v.um[g] = load_group(o.um.data(), g, kLanes[g]);
    v.us[g] = load_group(o.us.data(), g, kLanes[g]);
    v.uh[g] = load_group(o.uh.data(), g, kLanes[g]);
    v.zm[g] = load_group(o.zm.data(), g, kLanes[g]);
    v.zs[g] = load_group(o.zs.data(), g, kLanes[g]);
    v.zh[g] = load_group(o.zh.data(), g, kLanes[g]);
    v.k[g] = load_group(o.k.data(), g, kLanes[g]);
  }
  rank2<true>(p, v);
}

// split_term() of cvt_ekf.cpp per lane: b = bits(|v|) (vplzcntq), e = max(b - 31, 0),
// m = (v + half(e)) >> e, a rounding carry to |m| = 2^31 halved exactly (m even), shift =
// sh - e and its rounding constant. A zero lane (a pinned state) gives m = 0.
EBIKE_AVX512_INLINE void split(__m512i v, __m512i sh, __m512i& m, __m512i& shift, __m512i& half) {
  const __m512i one = _mm512_set1_epi64(1);
  const __m512i b =
      _mm512_sub_epi64(_mm512_set1_epi64(64), _mm512_lzcnt_epi64(_mm512_abs_epi64(v)));
  __m512i e = _mm512_max_epi64(_mm512_sub_epi64(b, _mm512_set1_epi64(31)), _mm512_setzero_si512());
  m = _mm512_srav_epi64(_mm512_add_epi64(v, _mm512_srli_epi64(_mm512_sllv_epi64(one, e), 1)), e);
  const __mmask8 carry =
      _mm512_cmpgt_epi64_mask(_mm512_abs_epi64(m), _mm512_set1_epi64(0x7FFFFFFF));
  m = _mm512_mask_srai_epi64(m, carry, m, 1);
  e = _mm512_mask_add_epi64(e, carry, e, one);
  shift = _mm512_sub_epi64(sh, e);
  half = _mm512_srli_epi64(_mm512_sllv_epi64(one, shift), 1);
}

// The OR of |P~_rc| over the upper triangle (c >= r), as rank2() returns it for the P~ it wrote.
EBIKE_AVX512_INLINE std::int64_t upper_mag(const EkfMatrix& p) {
  __m512i mag = _mm512_setzero_si512();
  for (std::size_t r = 0; r < kEkfStates; ++r)
    for (std::size_t g = r < 8 ? 0 : 1; g < 2; ++g) {
      const std::size_t first = r > 8 * g ? r - 8 * g : 0;
      const auto lanes = static_cast<__mmask8>(kLanes[g] & (0xFFU << first));
      // |-2^63| wraps to -2^63: negative, which fails the caller's < 2^62 test as it should.
      mag = _mm512_or_si512(mag, _mm512_abs_epi64(load_group(p[r].data(), g, lanes)));
    }
  return _mm512_reduce_or_epi64(mag);
}

// The rank-two update out of line, the operands in memory (Ops): inlined into its two callers
// it cost each a 1.9 KB frame (vector spills), over the tick's stack budget on the call chain
// update_scalar() -> gains_joseph_avx512() (codegen.assistd_tick_callgraph, host-tick 4096 B).
// The saturating variant is rare (P~ at 2^62 or more) and cold.
[[gnu::noinline]] EBIKE_AVX512 static std::int64_t rank2_exact(EkfMatrix& p, const Ops& o) {
  return _mm512_reduce_or_epi64(rank2<false>(p, o));
}
[[gnu::noinline, gnu::cold]] EBIKE_AVX512 static std::int64_t rank2_saturating(EkfMatrix& p,
                                                                               const Ops& o) {
  return _mm512_reduce_or_epi64(rank2<true>(p, o));
}

// The fast path of Ekf::joseph() on operands in registers: u~, z~ and K as int64 lanes, zero
// on the pinned states (joseph_update_avx512() loads them, gains_joseph_avx512() computed them).
EBIKE_AVX512_INLINE bool joseph_core(EkfMatrix& p, const __m512i (&uv)[2], const __m512i (&zv)[2],
                                     const __m512i (&kv)[2], int sh, std::int64_t& p_mag) {
  // Ekf::joseph()'s decision: bits(|v|) < 31 + sh for every u~, z~, i.e. |v| < 2^(30 + sh), as
  // one unsigned compare per lane (|-2^63| = 2^63 unsigned has 64 bits, as in the generic
  // test); no reduction. Where 30 + sh > 63 every value passes, where 30 + sh < 0 none.
  if (30 + sh < 0) return false;  // (sh >= 0 from the gains; the tests pass any shift)
  if (30 + sh < 64) {
    const __m512i lim = _mm512_set1_epi64(static_cast<std::int64_t>(std::uint64_t{1} << (30 + sh)));
    __mmask8 over = 0;
    for (std::size_t g = 0; g < 2; ++g)
      over = static_cast<__mmask8>(over | _mm512_cmpge_epu64_mask(_mm512_abs_epi64(uv[g]), lim) |
                                   _mm512_cmpge_epu64_mask(_mm512_abs_epi64(zv[g]), lim));
    if (over != 0) return false;
  }
  Ops o;  // every member set below (split() and the gains; as row in rank2())
  const __m512i shv = _mm512_set1_epi64(sh);
  for (std::size_t g = 0; g < 2; ++g) {
    split(uv[g], shv, o.um[g], o.us[g], o.uh[g]);
    split(zv[g], shv, o.zm[g], o.zs[g], o.zh[g]);
    o.k[g] = kv[g];
  }
  // No difference can overflow where |P~_rc| < 2^62 (the static Cauchy-Schwarz bound does not
  // hold for the integer P~ and gain, so the bound is the data's: the OR of |P~_rc|):
  // - each term t = (m K + h) >> s, |K| < 2^31, has |t| <= 2^61 once the decision above
  //   accepted (bits(v) = b <= 30 + sh): with e = 0, m = v and s = sh: sh = 0 gives b <= 30,
  //   |t| = |m K| < 2^61; sh >= 1 gives |m K| < 2^62, s >= 1; with e = b - 31 > 0, |m| < 2^31
  //   and s = sh + 31 - b >= 1; after a rounding carry |m| = 2^30, s >= 0. (|x| < 2^a, s >= 1:
  //   (x + 2^(s-1)) >> s lies in [-2^(a-s), 2^(a-s)] for a >= s.)
  // - so |t1 + t2| <= 2^62 and |P~_rc - t1 - t2| <= 2^63 - 1: the plain difference is sub()'s
  //   value (never -2^63 either: its max with -kMax is a no-op).
  // Decided once per update. p_mag is the previous update's rank2() result within correct();
  // tests/cvt/ekf_simd_test.cpp drives updates at this bound (a kernel without the P~ test fails).
  if (p_mag < 0) p_mag = upper_mag(p);
  const bool exact = p_mag >= 0 && p_mag < (std::int64_t{1} << 62);
  p_mag = exact ? rank2_exact(p, o) : rank2_saturating(p, o);
  return true;
}

EBIKE_AVX512 bool joseph_update_avx512(EkfMatrix& p, const EkfVector& u, const EkfVector& z,
                                       const std::array<std::int32_t, kEkfStates>& kq,
                                       JosephShape shape, std::int64_t& p_mag) noexcept {
  const std::uint32_t live_mask = shape.live_mask;
  const __mmask8 live[2] = {static_cast<__mmask8>(live_mask & 0xFFU),
                            static_cast<__mmask8>((live_mask >> 8) & kLanes[1])};
  __m512i uv[2], zv[2], kv[2];
  for (std::size_t g = 0; g < 2; ++g) {
    uv[g] = load_group(u.data(), g, live[g]);
    zv[g] = load_group(z.data(), g, live[g]);
  }
  // K as int64 lanes (zero on pinned states).
  kv[0] = _mm512_maskz_mov_epi64(
      live[0],
      _mm512_cvtepi32_epi64(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(kq.data()))));
  kv[1] = _mm512_maskz_mov_epi64(
      live[1], _mm512_cvtepi32_epi64(_mm256_zextsi128_si256(
                   _mm_loadl_epi64(reinterpret_cast<const __m128i*>(kq.data() + 8)))));
  return joseph_core(p, uv, zv, kv, shape.sh, p_mag);
}

// As propagate_rows_generic, the ten columns as two lane groups: each FEntry is a broadcast
// multiplier over a contiguous row of P~ (or of T~ for beta').
EBIKE_AVX512 bool propagate_rows_avx512(const EkfMatrix& p, std::array<EkfVector, 4>& t,
                                        const FRows& fe, const std::array<std::uint32_t, 4>& fn,
                                        const std::array<FEntry, 2>& fb) noexcept {
  __m512i mag = _mm512_setzero_si512();
  for (std::size_t q = 0; q < 4; ++q) {
    const std::size_t i = (q + 2) & 3U;  // rows 2, 3, 0, 1
    __m512i acc[2];
    for (std::size_t g = 0; g < 2; ++g) {
      acc[g] = load_group(p[i].data(), g, kLanes[g]);
      mag = or_mag(mag, acc[g]);
    }
    for (std::uint32_t e = 0; e < fn[i]; ++e) {
      const FEntry& f = fe[i][e];
      const Mult mu = mult(f);
      for (std::size_t g = 0; g < 2; ++g) {
        const __m512i a = load_group(p[f.col].data(), g, kLanes[g]);
        mag = or_mag(mag, a);
        acc[g] = _mm512_add_epi64(acc[g], mul_s32_right(a, mu.m, mu.negative, mu.k, mu.half_k));
      }
    }
    if (i < 2 && fb[i].m != 0) {
      const Mult mu = mult(fb[i]);
      for (std::size_t g = 0; g < 2; ++g) {
        const __m512i a = load_group(t[i + 2].data(), g, kLanes[g]);
        acc[g] = _mm512_add_epi64(acc[g], mul_s32_right(a, mu.m, mu.negative, mu.k, mu.half_k));
      }
    }
    for (std::size_t g = 0; g < 2; ++g) store_group(t[i].data(), g, acc[g]);
  }
  return _mm512_reduce_or_epi64(mag) < (std::int64_t{1} << 57);
}

// base[idx] per lane. GCC 12 defines the gather intrinsics as macros at -O0 that pass the
// all-ones __mmask8 as a char (-Wsign-conversion on its own header): off for this one line.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wsign-conversion"
EBIKE_AVX512_INLINE __m512i gather(__m512i idx, const std::int64_t* base) {
  return _mm512_i64gather_epi64(idx, base, 8);
}
// src where a lane of m is clear, base[idx] where it is set (only those are read).
EBIKE_AVX512_INLINE __m512i gather(__m512i src, __mmask8 m, __m512i idx, const std::int64_t* base) {
  return _mm512_mask_i64gather_epi64(src, m, idx, base, 8);
}
#pragma GCC diagnostic pop

// ---- update_scalar()'s passes ----

// add(a, b) of cvt_ekf.cpp per lane: ~(a ^ b) & (a ^ r) is negative exactly where a + b
// overflowed (vpternlogq 0x42: truth-table bits 1 and 6); the saturated value is kMax for
// b >= 0 and -2^63 otherwise, which the max raises to -kMax (as it does a sum of -2^63).
EBIKE_AVX512_INLINE __m512i sat_add(__m512i a, __m512i b) {
  const __m512i r = _mm512_add_epi64(a, b);
  const __mmask8 ovf =
      _mm512_cmplt_epi64_mask(_mm512_ternarylogic_epi64(a, b, r, 0x42), _mm512_setzero_si512());
  const __m512i sat = _mm512_xor_si512(_mm512_srai_epi64(b, 63), _mm512_set1_epi64(kMax));
  return _mm512_max_epi64(_mm512_mask_blend_epi64(ovf, r, sat), _mm512_set1_epi64(-kMax));
}

// mul_u32(a, m, shift) of cvt_ekf.cpp per lane for shift in [32, 64], m an unsigned 32-bit
// multiplier broadcast: lo = al m (vpmuludq, exact), ah m from vpmuldq, which reads m as
// m - 2^32 when m >= 2^31 (so ah 2^32 is added back), hi = ah m + (lo >> 32); then the shift's
// branch: (hi + 2^(k-1)) >> k with k = shift - 32 per lane (kv) for shift > 32, or hi +
// ((lo mod 2^32 + 2^31) >> 32) where the shift is 32 (mask exact32).
EBIKE_AVX512_INLINE __m512i mul_u32v(__m512i a, std::uint32_t m, __m512i kv, __mmask8 exact32) {
  const __m512i mv = _mm512_set1_epi64(static_cast<std::int64_t>(m));
  const __m512i lo = _mm512_mul_epu32(a, mv);
  const __m512i ah = _mm512_srai_epi64(a, 32);
  __m512i ahm = _mm512_mul_epi32(ah, mv);
  if (m >= 0x80000000U) ahm = _mm512_add_epi64(ahm, _mm512_slli_epi64(ah, 32));
  const __m512i hi = _mm512_add_epi64(ahm, _mm512_srli_epi64(lo, 32));
  const __m512i one = _mm512_set1_epi64(1);
  const __m512i right = _mm512_srav_epi64(
      _mm512_add_epi64(hi, _mm512_sllv_epi64(one, _mm512_sub_epi64(kv, one))), kv);
  const __m512i l32 = _mm512_and_si512(lo, _mm512_set1_epi64(0xFFFFFFFFLL));
  const __m512i at32 = _mm512_add_epi64(
      hi, _mm512_srli_epi64(_mm512_add_epi64(l32, _mm512_set1_epi64(0x80000000LL)), 32));
  return _mm512_mask_blend_epi64(exact32, right, at32);
}

// negate_if(a, mask) of cvt_ekf.cpp: (a ^ mask) - mask.
EBIKE_AVX512_INLINE __m512i negate_if(__m512i a, std::int64_t mask) {
  const __m512i mv = _mm512_set1_epi64(mask);
  return _mm512_sub_epi64(_mm512_xor_si512(a, mv), mv);
}

// Entry (i, c) of the upper-triangle P~ for lanes i: p[min(i, c)][max(i, c)]. The entries
// i >= c are row c's, loaded whole; only those i < c are gathered from column c (the gather was
// ~6 % of the step with both lane groups gathered on every column: the torque channels' columns
// 7, 8 now gather 7 and 8 words, the angle and speed columns 0..2 at most two).
EBIKE_AVX512_INLINE __m512i upper_column(const EkfMatrix& p, std::size_t c, std::size_t g) {
  if (g == 1) {  // i = 8, 9
    if (c <= 8) return load_group(p[c].data(), 1, kLanes[1]);
    return _mm512_zextsi128_si512(_mm_set_epi64x(p[9][9], p[8][9]));  // c = 9
  }
  const __m512i i10 = _mm512_set_epi64(70, 60, 50, 40, 30, 20, 10, 0);
  const __m512i idx = _mm512_add_epi64(i10, _mm512_set1_epi64(static_cast<std::int64_t>(c)));
  if (c >= 8) return gather(idx, p.data()->data());
  const __m512i row = load_group(p[c].data(), 0, kLanes[0]);
  if (c == 0) return row;
  return gather(row, static_cast<__mmask8>((1U << c) - 1U), idx, p.data()->data());
}

EBIKE_AVX512_INLINE __m512i h_term(const EkfMatrix& p, const HEntry& h, std::size_t g) {
  const int shift = h.shift;
  const __m512i kv = _mm512_set1_epi64(shift > 32 ? shift - 32 : 1);
  return mul_u32v(negate_if(upper_column(p, h.col, g), h.neg_mask), h.mag, kv,
                  shift == 32 ? 0xFF : 0x00);
}

EBIKE_AVX512 bool u_row_avx512(const EkfMatrix& p, const std::array<HEntry, 2>& hr,
                               std::uint32_t nh, bool unit, EkfVector& u) noexcept {
  if (!unit)
    for (std::uint32_t e = 0; e < nh; ++e)
      if (hr[e].shift < 32 || hr[e].shift > 64) return false;
  for (std::size_t g = 0; g < 2; ++g) {
    __m512i acc{};
    if (unit) {
      acc = upper_column(p, hr[0].col, g);
    } else {
      acc = h_term(p, hr[0], g);
      if (nh > 1) acc = sat_add(acc, h_term(p, hr[1], g));
    }
    store_group(u.data(), g, acc);
  }
  return true;
}

EBIKE_AVX512 bool state_step_avx512(EkfVector& x, const EkfVector& u, std::uint32_t active_mask,
                                    std::int64_t nu_sign, std::uint32_t w_mag,
                                    int shift_base) noexcept {
  // k_i = shift_i - 32 from a constant table (a table built with scalar stores just before
  // would stall the vector load: no store forwarding from narrower stores); every active
  // shift_i = shift_base + c_i in [33, 64], i.e. k_i in [1, 32], checked on the lanes before
  // anything is written.
  __m512i kvs[2];
  __mmask8 out = 0;
  for (std::size_t g = 0; g < 2; ++g) {
    const auto act = static_cast<__mmask8>((active_mask >> (8 * g)) & kLanes[g]);
    kvs[g] = _mm512_add_epi64(_mm512_load_si512(kCovScale64[g].data()),
                              _mm512_set1_epi64(shift_base - 32));
    out = static_cast<__mmask8>(out |
                                _mm512_mask_cmplt_epi64_mask(act, kvs[g], _mm512_set1_epi64(1)) |
                                _mm512_mask_cmpgt_epi64_mask(act, kvs[g], _mm512_set1_epi64(32)));
  }
  if (out != 0) return false;
  for (std::size_t g = 0; g < 2; ++g) {
    const auto act = static_cast<__mmask8>((active_mask >> (8 * g)) & kLanes[g]);
    // (an inactive lane's k only needs to be >= 1: its result is not stored)
    const __m512i kv = _mm512_max_epi64(kvs[g], _mm512_set1_epi64(1));
    const __m512i inc =
        mul_u32v(negate_if(load_group(u.data(), g, kLanes[g]), nu_sign), w_mag, kv, 0);
    const __m512i old = load_group(x.data(), g, kLanes[g]);
    store_group(x.data(), g, _mm512_mask_mov_epi64(old, act, sat_add(old, inc)));
  }
  return true;
}

// The tail of mul_s32 / mul_u32 of cvt_ekf.cpp per lane, from hi and lo of the 64 x 32-bit
// product and a broadcast shift in [0, 64]: (hi + 2^(k-1)) >> k, k = shift - 32, for shift >
// 32; hi + ((lo mod 2^32 + 2^31) >> 32) at 32; below, hi 2^k' + round(lo mod 2^32 / 2^shift)
// with k' = 32 - shift, saturated to +-kMax where |hi| > kMax >> k' (its branch: the sum is
// add() there, which cannot overflow once |hi| <= kMax >> k').
EBIKE_AVX512_INLINE __m512i round_shift(__m512i hi, __m512i lo, int shift) {
  if (shift > 32) {
    const int k = shift - 32;
    return _mm512_sra_epi64(_mm512_add_epi64(hi, _mm512_set1_epi64(std::int64_t{1} << (k - 1))),
                            _mm_cvtsi64_si128(k));
  }
  const __m512i l32 = _mm512_and_si512(lo, _mm512_set1_epi64(0xFFFFFFFFLL));
  if (shift == 32)
    return _mm512_add_epi64(
        hi, _mm512_srli_epi64(_mm512_add_epi64(l32, _mm512_set1_epi64(0x80000000LL)), 32));
  const int k = 32 - shift;
  const std::int64_t lim = kMax >> k;
  const __m512i frac =
      shift == 0 ? l32
                 : _mm512_srl_epi64(
                       _mm512_add_epi64(l32, _mm512_set1_epi64(std::int64_t{1} << (shift - 1))),
                       _mm_cvtsi64_si128(shift));
  const __m512i r = sat_add(_mm512_sll_epi64(hi, _mm_cvtsi64_si128(k)), frac);
  const __mmask8 over = _mm512_cmpgt_epi64_mask(hi, _mm512_set1_epi64(lim));
  const __mmask8 under = _mm512_cmplt_epi64_mask(hi, _mm512_set1_epi64(-lim));
  return _mm512_mask_mov_epi64(_mm512_mask_mov_epi64(r, over, _mm512_set1_epi64(kMax)), under,
                               _mm512_set1_epi64(-kMax));
}

// gains_avx512(), with u~, z~ and K also left in registers (uv, zv, kv) for
// gains_joseph_avx512(). Only K is zero off the active states: uv (and so zv) is loaded
// unmasked, and gains_joseph_avx512() masks u~ and z~ by the live states itself - keep that
// masking if this changes.
EBIKE_AVX512_INLINE int gains_core(const EkfVector& u, const GainInputs& in,
                                   std::array<std::int32_t, kEkfStates>& kq, EkfVector& z,
                                   __m512i (&uv)[2], __m512i (&zv)[2], __m512i (&kv)[2]) {
  const std::uint32_t active_mask = in.active_mask;
  const int n = in.n;
  const std::uint64_t big_r = in.big_r;
  const std::int64_t s = in.s;
  __m512i umax = _mm512_setzero_si512();
  for (std::size_t g = 0; g < 2; ++g) {
    uv[g] = load_group(u.data(), g, kLanes[g]);
    const auto act = static_cast<__mmask8>((active_mask >> (8 * g)) & kLanes[g]);
    umax = _mm512_mask_max_epi64(umax, act, umax, _mm512_abs_epi64(uv[g]));
  }
  // update_scalar()'s block gain exponent, from max |u~| over the active states.
  const auto mx = static_cast<std::uint64_t>(_mm512_reduce_max_epi64(umax));
  const int ub = mx == 0 ? 0 : 64 - __builtin_clzll(mx);
  int t = ub + 1 > 32 ? ub + 1 : 32;
  int sh = 94 - n - t;
  if (sh < 0) {
    t += -sh;
    sh = 0;
  }
  if (t > 64) return -1;  // the caller's scalar loop (its zero-gain branch)
  const std::uint64_t r32_wide = big_r >> 31;
  const auto r32 = static_cast<std::uint32_t>(r32_wide > 0xFFFFFFFFULL ? 0xFFFFFFFFULL : r32_wide);
  const __m512i tk = _mm512_set1_epi64(t - 32);
  const __m512i sv = _mm512_set1_epi64(s);
  const __m512i s_lo = _mm512_and_si512(sv, _mm512_set1_epi64(0xFFFFFFFFLL));
  const __m512i s_hi = _mm512_srai_epi64(sv, 32);
  for (std::size_t g = 0; g < 2; ++g) {
    const auto act = static_cast<__mmask8>((active_mask >> (8 * g)) & kLanes[g]);
    // K_j = clamp(mul_u32(u~_j, R32, t), +-(2^31 - 1)) on the active states, 0 elsewhere
    // (t = 32 takes mul_u32's exact-32 branch).
    __m512i kj = mul_u32v(uv[g], r32, tk, t == 32 ? 0xFF : 0x00);
    kj = _mm512_max_epi64(_mm512_min_epi64(kj, _mm512_set1_epi64(0x7FFFFFFF)),
                          _mm512_set1_epi64(-0x7FFFFFFF));
    kj = _mm512_maskz_mov_epi64(act, kj);
    // z~_j = sub(u~_j, mul_s32(s~, K_j, sh)): s~ broadcast, K_j signed per lane (vpmuludq of
    // s_lo with K_j mod 2^32, minus s_lo 2^32 where K_j < 0).
    __m512i lo = _mm512_mul_epu32(s_lo, kj);
    lo = _mm512_mask_sub_epi64(lo, _mm512_cmplt_epi64_mask(kj, _mm512_setzero_si512()), lo,
                               _mm512_slli_epi64(s_lo, 32));
    const __m512i hi = _mm512_add_epi64(_mm512_mul_epi32(s_hi, kj), _mm512_srai_epi64(lo, 32));
    zv[g] = sat_sub(uv[g], round_shift(hi, lo, sh));
    kv[g] = kj;
    store_group(z.data(), g, zv[g]);
    if (g == 0) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(kq.data()), _mm512_cvtepi64_epi32(kj));
    } else {
      _mm_storel_epi64(reinterpret_cast<__m128i*>(kq.data() + 8),
                       _mm256_castsi256_si128(_mm512_cvtepi64_epi32(kj)));
    }
  }
  return sh;
}

EBIKE_AVX512 int gains_avx512(const EkfVector& u, const GainInputs& in,
                              std::array<std::int32_t, kEkfStates>& kq, EkfVector& z) noexcept {
  __m512i uv[2], zv[2], kv[2];
  return gains_core(u, in, kq, z, uv, zv, kv);
}

EBIKE_AVX512 GainsJoseph gains_joseph_avx512(EkfMatrix& p, const EkfVector& u, const GainInputs& in,
                                             std::array<std::int32_t, kEkfStates>& kq, EkfVector& z,
                                             std::int64_t& p_mag) noexcept {
  __m512i uv[2], zv[2], kv[2];
  const int sh = gains_core(u, in, kq, z, uv, zv, kv);
  if (sh < 0) return GainsJoseph{-1, false};
  // joseph_update_avx512()'s operands: u~ and z~ on the live states (K is zero off the active
  // ones, a subset).
  for (std::size_t g = 0; g < 2; ++g) {
    const auto live = static_cast<__mmask8>((in.live_mask >> (8 * g)) & kLanes[g]);
    uv[g] = _mm512_maskz_mov_epi64(live, uv[g]);
    zv[g] = _mm512_maskz_mov_epi64(live, zv[g]);
  }
  return GainsJoseph{sh, joseph_core(p, uv, zv, kv, sh, p_mag)};
}

}  // namespace ebike::fixed::cvt::detail

#pragma GCC diagnostic pop

#endif
