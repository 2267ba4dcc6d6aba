// AVX-512 kernels of the fixed CVT EKF (ebike/fixed/cvt/ekf_simd.hpp), x86-64 only: compiled
// with target("avx512f,avx512cd") on the baseline ISA and called only where the CPU has both. Each is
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

// avx512f, and avx512cd for vplzcntq (simd_supported() checks both).
#define EBIKE_AVX512 __attribute__((target("avx512f,avx512cd")))
#define EBIKE_AVX512_INLINE __attribute__((target("avx512f,avx512cd"), always_inline)) inline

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
  return __builtin_cpu_supports("avx512f") != 0 && __builtin_cpu_supports("avx512cd") != 0;
}

// Joseph operands in registers: lane group g holds states 8 g .. 8 g + 7 (8, 9 in group 1).
struct Ops {
  __m512i um[2], us[2], uh[2], zm[2], zs[2], zh[2], k[2];
};

// Row r of the upper triangle, lanes c >= r (the ten columns as lane groups 0..7 and 8, 9):
// P~_rc -= ((um_r K_c + uh_r) >> us_r) + ((zm_c K_r + zh_c) >> zs_c), i.e. one broadcast and
// one per-lane operand in each product. Each entry is read and written once, as in the generic
// kernel, so the results are its values; the lower triangle is not touched. kSaturate = false
// where the caller proved that no difference overflows (joseph_update_avx512()): the plain
// difference is then sub()'s value. Returns the OR of |P~_rc| over the new upper triangle (a
// bound of the same bit length as its largest entry, for the next update's proof).
template <bool kSaturate>
EBIKE_AVX512_INLINE __m512i rank2(EkfMatrix& p, const Ops& o) {
  __m512i mag = _mm512_setzero_si512();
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
  for (std::size_t r = 0; r < kEkfStates; ++r) {
    const __m512i ur = _mm512_set1_epi64(row[0][r]), uhr = _mm512_set1_epi64(row[1][r]);
    const __m512i usr = _mm512_set1_epi64(row[2][r]), kr = _mm512_set1_epi64(row[3][r]);
    for (std::size_t g = r < 8 ? 0 : 1; g < 2; ++g) {
      // lanes c >= r of the group: bits (r - 8 g) .. of kLanes[g]
      const std::size_t first = r > 8 * g ? r - 8 * g : 0;
      const auto lanes = static_cast<__mmask8>(kLanes[g] & (0xFFU << first));
      const __m512i t1 =
          _mm512_srav_epi64(_mm512_add_epi64(_mm512_mul_epi32(ur, o.k[g]), uhr), usr);
      const __m512i t2 =
          _mm512_srav_epi64(_mm512_add_epi64(_mm512_mul_epi32(o.zm[g], kr), o.zh[g]), o.zs[g]);
      const __m512i old = load_group(p[r].data(), g, kLanes[g]);  // lanes c < r: stored back
      const __m512i d = _mm512_add_epi64(t1, t2);
      const __m512i v = kSaturate ? sat_sub(old, d) : _mm512_sub_epi64(old, d);
      mag = _mm512_mask_or_epi64(mag, lanes, mag, _mm512_abs_epi64(v));  // |v| <= kMax
      store_group(p[r].data(), g, _mm512_mask_mov_epi64(old, lanes, v));
    }
  }
  return mag;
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

EBIKE_AVX512 bool joseph_update_avx512(EkfMatrix& p, const EkfVector& u, const EkfVector& z,
                                       const std::array<std::int32_t, kEkfStates>& kq,
                                       JosephShape shape, std::int64_t& p_mag) noexcept {
  const std::uint32_t live_mask = shape.live_mask;
  const int sh = shape.sh;
  __m512i uv[2], zv[2];
  __m512i umax = _mm512_setzero_si512(), zmax = _mm512_setzero_si512();
  const __mmask8 live[2] = {static_cast<__mmask8>(live_mask & 0xFFU),
                            static_cast<__mmask8>((live_mask >> 8) & kLanes[1])};
  for (std::size_t g = 0; g < 2; ++g) {
    uv[g] = load_group(u.data(), g, live[g]);
    zv[g] = load_group(z.data(), g, live[g]);
    umax = _mm512_max_epi64(umax, _mm512_abs_epi64(uv[g]));
    zmax = _mm512_max_epi64(zmax, _mm512_abs_epi64(zv[g]));
  }
  // Ekf::joseph()'s decision: every |u~|, |z~| below 2^(31 + sh) (|u~| <= 2^63 - 1).
  const auto bits = [](std::int64_t v) {
    return 64 - __builtin_clzll(static_cast<unsigned long long>(v) | 1ULL) - (v == 0 ? 1 : 0);
  };
  if (!(bits(_mm512_reduce_max_epi64(umax)) < 31 + sh &&
        bits(_mm512_reduce_max_epi64(zmax)) < 31 + sh))
    return false;
  Ops o;  // every member set below (split() and the gains; as row in rank2())
  const __m512i shv = _mm512_set1_epi64(sh);
  for (std::size_t g = 0; g < 2; ++g) {
    split(uv[g], shv, o.um[g], o.us[g], o.uh[g]);
    split(zv[g], shv, o.zm[g], o.zs[g], o.zh[g]);
  }
  // K as int64 lanes (zero on pinned states).
  o.k[0] = _mm512_maskz_mov_epi64(
      live[0],
      _mm512_cvtepi32_epi64(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(kq.data()))));
  o.k[1] = _mm512_maskz_mov_epi64(
      live[1], _mm512_cvtepi32_epi64(_mm256_zextsi128_si256(
                   _mm_loadl_epi64(reinterpret_cast<const __m128i*>(kq.data() + 8)))));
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
  p_mag = _mm512_reduce_or_epi64(exact ? rank2<false>(p, o) : rank2<true>(p, o));
  return true;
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

// Entry (i, c) of the upper-triangle P~ for lanes i: p[min(i, c)][max(i, c)], gathered.
EBIKE_AVX512_INLINE __m512i upper_column(const EkfMatrix& p, std::size_t c, std::size_t g) {
  const __m512i i = _mm512_add_epi64(_mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0),
                                     _mm512_set1_epi64(static_cast<std::int64_t>(8 * g)));
  const auto ci = static_cast<std::int64_t>(c);
  const __m512i cv = _mm512_set1_epi64(ci);
  const __m512i i10 = _mm512_add_epi64(_mm512_slli_epi64(i, 3), _mm512_slli_epi64(i, 1));
  const __mmask8 below = _mm512_cmple_epi64_mask(i, cv);  // i <= c: row i, column c
  const __m512i idx = _mm512_mask_blend_epi64(
      below, _mm512_add_epi64(_mm512_set1_epi64(10 * ci), i), _mm512_add_epi64(i10, cv));
  // Lanes beyond the ten read entry 0 and are cleared.
  return _mm512_maskz_mov_epi64(kLanes[g],
                                gather(_mm512_maskz_mov_epi64(kLanes[g], idx), p.data()->data()));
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
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    if (((active_mask >> i) & 1U) == 0) continue;
    const int shift = shift_base + kCovScale[i];
    if (shift < 33 || shift > 64) return false;
  }
  for (std::size_t g = 0; g < 2; ++g) {
    const auto act = static_cast<__mmask8>((active_mask >> (8 * g)) & kLanes[g]);
    // k_i = shift_i - 32 from a constant table (a table built with scalar stores just before
    // would stall the vector load: no store forwarding from narrower stores).
    const __m512i kv = _mm512_max_epi64(_mm512_add_epi64(_mm512_load_si512(kCovScale64[g].data()),
                                                         _mm512_set1_epi64(shift_base - 32)),
                                        _mm512_set1_epi64(1));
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

EBIKE_AVX512 int gains_avx512(const EkfVector& u, const GainInputs& in,
                              std::array<std::int32_t, kEkfStates>& kq, EkfVector& z) noexcept {
  const std::uint32_t active_mask = in.active_mask;
  const int n = in.n;
  const std::uint64_t big_r = in.big_r;
  const std::int64_t s = in.s;
  __m512i uv[2];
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
    store_group(z.data(), g, sat_sub(uv[g], round_shift(hi, lo, sh)));
    if (g == 0) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(kq.data()), _mm512_cvtepi64_epi32(kj));
    } else {
      _mm_storel_epi64(reinterpret_cast<__m128i*>(kq.data() + 8),
                       _mm256_castsi256_si128(_mm512_cvtepi64_epi32(kj)));
    }
  }
  return sh;
}

}  // namespace ebike::fixed::cvt::detail

#pragma GCC diagnostic pop

#endif
