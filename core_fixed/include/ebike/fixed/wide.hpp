// Wide-integer helpers for the math kernels: a 64 x 64 -> 128-bit product, and that product
// rounded, shifted and saturated.
//
// Conventions
// - "Q1.63u" below is an unsigned 64-bit word with value raw / 2^63, range [0, 2).
// - mul_q63 rounds to nearest (ties up); the kernels only use it on values in [0, 1], whose
//   products also lie in [0, 1], so it never overflows there.
// - Two implementations of every kernel, with bit-identical results: the portable one from
//   32-bit limbs (*_limbs: compiles for 32-bit Cortex-M0+, armhf and any other target), and on
//   targets whose compiler has a native 128-bit integer (__SIZEOF_INT128__: x86-64, aarch64)
//   one on that type, which is a single 64 x 64 -> 128-bit multiply there. The unsuffixed name
//   picks the native one where it exists (kHasNativeWide). The portable ones stay compiled on
//   every target so that tests/fixed/wide_kernel_test.cpp can compare the two.
#pragma once

#include <cstdint>

namespace ebike::fixed::detail {

#if defined(__SIZEOF_INT128__)
#define EBIKE_FIXED_NATIVE_WIDE 1
__extension__ using NativeU128 = unsigned __int128;
#else
#define EBIKE_FIXED_NATIVE_WIDE 0
#endif
inline constexpr bool kHasNativeWide = EBIKE_FIXED_NATIVE_WIDE != 0;

struct U128 {
  std::uint64_t hi;
  std::uint64_t lo;
};

// Exact 128-bit product of two 64-bit words from four 32 x 32 -> 64 partial products.
constexpr U128 mul_wide_limbs(std::uint64_t a, std::uint64_t b) noexcept {
  constexpr std::uint64_t kLow = 0xFFFFFFFFULL;
  const std::uint64_t a0 = a & kLow;
  const std::uint64_t a1 = a >> 32;
  const std::uint64_t b0 = b & kLow;
  const std::uint64_t b1 = b >> 32;
  const std::uint64_t p00 = a0 * b0;
  const std::uint64_t p01 = a0 * b1;
  const std::uint64_t p10 = a1 * b0;
  const std::uint64_t p11 = a1 * b1;
  // Sum of three values < 2^32 each: cannot overflow 64 bits.
  const std::uint64_t mid = (p00 >> 32) + (p01 & kLow) + (p10 & kLow);
  return U128{p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32), (mid << 32) | (p00 & kLow)};
}

// Exact 128-bit product (native where available).
constexpr U128 mul_wide(std::uint64_t a, std::uint64_t b) noexcept {
#if EBIKE_FIXED_NATIVE_WIDE
  const NativeU128 p = static_cast<NativeU128>(a) * b;
  return U128{static_cast<std::uint64_t>(p >> 64), static_cast<std::uint64_t>(p)};
#else
  return mul_wide_limbs(a, b);
#endif
}

// High 64 bits of the product: (a * b) >> 64, truncated.
constexpr std::uint64_t mul_hi(std::uint64_t a, std::uint64_t b) noexcept {
  return mul_wide(a, b).hi;
}

// Product of two Q1.63u values, rounded to nearest: (a * b + 2^62) >> 63.
constexpr std::uint64_t mul_q63(std::uint64_t a, std::uint64_t b) noexcept {
  const U128 p = mul_wide(a, b);
  const std::uint64_t lo = p.lo + (std::uint64_t{1} << 62);
  const std::uint64_t hi = p.hi + (lo < p.lo ? 1U : 0U);
  return (hi << 1) | (lo >> 63);
}

inline constexpr std::uint64_t kWideMax = 0x7FFFFFFFFFFFFFFFULL;

// round(p / 2^r) for a 128-bit p and 1 <= r (ties up; 0 for r > 127). The result is the low 64
// bits of the rounded quotient: the callers keep it below 2^64 (p < 2^127 for the carry).
constexpr std::uint64_t shr_round_limbs(U128 p, int r) noexcept {
  if (r > 127) return 0;
  std::uint64_t hi = p.hi, lo = p.lo;
  if (r <= 64) {
    const std::uint64_t s = lo + (std::uint64_t{1} << (r - 1));
    hi += s < lo ? 1U : 0U;
    lo = s;
  } else {
    hi += std::uint64_t{1} << (r - 65);
  }
  if (r < 64) return (lo >> r) | (hi << (64 - r));
  if (r == 64) return hi;
  return hi >> (r - 64);
}

constexpr std::uint64_t shr_round(U128 p, int r) noexcept {
#if EBIKE_FIXED_NATIVE_WIDE
  if (r > 127) return 0;
  const NativeU128 v = ((static_cast<NativeU128>(p.hi) << 64) | p.lo) + (NativeU128{1} << (r - 1));
  return static_cast<std::uint64_t>(v >> r);
#else
  return shr_round_limbs(p, r);
#endif
}

// Magnitudes ua, ub <= 2^63: round(ua ub / 2^shift) (half up), saturated to 2^63 - 1; shift <= 0
// shifts left (saturating). Portable: the zero and one-factor-below-2^32 cases (pinned rows of P,
// h, most gear constants, the trigonometry) take one or two 32 x 32 products instead of four.
// always_inline: the callers are the kernels' own out-of-line bodies (a call frame here would
// deepen the Cortex-M0+ stack chain).
[[gnu::always_inline]] constexpr std::uint64_t mul_shift_mag_limbs(std::uint64_t ua,
                                                                   std::uint64_t ub,
                                                                   int shift) noexcept {
  if (ua == 0 || ub == 0) return 0;
  std::uint64_t hi = 0, lo = 0;
  if (((ua | ub) >> 32) == 0) {
    lo = ua * ub;  // both below 2^32: one 64-bit product is exact
  } else if ((ua >> 32) == 0 || (ub >> 32) == 0) {
    const std::uint64_t small = (ua >> 32) == 0 ? ua : ub;
    const std::uint64_t large = (ua >> 32) == 0 ? ub : ua;
    const std::uint64_t p0 = (large & 0xFFFFFFFFULL) * small;
    const std::uint64_t p1 = (large >> 32) * small + (p0 >> 32);
    hi = p1 >> 32;
    lo = (p1 << 32) | (p0 & 0xFFFFFFFFULL);
  } else {
    const U128 p = mul_wide_limbs(ua, ub);
    hi = p.hi;
    lo = p.lo;
  }
  if (shift <= 0) {
    const int left = -shift;
    if (hi != 0 || left >= 63 || lo > (kWideMax >> left)) return kWideMax;
    return lo << left;
  }
  if (shift >= 127) return 0;
  // Round half up on the magnitude: add 2^(shift-1) with carry (ua ub <= 2^126: no overflow).
  if (shift - 1 < 64) {
    const std::uint64_t half = std::uint64_t{1} << (shift - 1);
    const std::uint64_t s = lo + half;
    hi += s < lo ? 1U : 0U;
    lo = s;
  } else {
    hi += std::uint64_t{1} << (shift - 65);
  }
  std::uint64_t rhi = 0, rlo = 0;
  if (shift < 64) {
    rhi = hi >> shift;
    rlo = (lo >> shift) | (hi << (64 - shift));
  } else {
    rlo = hi >> (shift - 64);
  }
  return (rhi != 0 || rlo > kWideMax) ? kWideMax : rlo;
}

[[gnu::always_inline]] constexpr std::uint64_t mul_shift_mag(std::uint64_t ua, std::uint64_t ub,
                                                             int shift) noexcept {
#if EBIKE_FIXED_NATIVE_WIDE
  const NativeU128 p = static_cast<NativeU128>(ua) * ub;  // <= 2^126
  if (shift <= 0) {
    const int left = -shift;
    if (p == 0) return 0;  // as the portable path: a zero operand never saturates
    if (left >= 63 || p > (kWideMax >> left)) return kWideMax;
    return static_cast<std::uint64_t>(p) << left;
  }
  if (shift >= 127) return 0;
  const NativeU128 q = (p + (NativeU128{1} << (shift - 1))) >> shift;  // < 2^127: no carry out
  return q > kWideMax ? kWideMax : static_cast<std::uint64_t>(q);
#else
  return mul_shift_mag_limbs(ua, ub, shift);
#endif
}

// Signed a b / 2^kShift with the magnitude rounded half up (ties away from zero) and saturated
// to +-(2^63 - 1): for every a, b (-2^63 included) the value of sign(a b) mul_shift_mag(|a|,
// |b|, kShift). With the native 128-bit integer it is one signed 64 x 64 -> 128-bit multiply
// and no branch on the signs: for p = a b < 0, -floor((|p| + 2^(k-1)) / 2^k) = floor((p +
// 2^(k-1) - 1) / 2^k), so the rounding constant is 2^(k-1) minus the sign bit of p, and an
// arithmetic shift floors (|p| <= 2^126: the sum cannot overflow). The clamp to [-kMax, kMax]
// is -min(magnitude, kMax) on the negative side. A zero operand gives p = 0 and 0.
template <int kShift>
[[gnu::always_inline]] constexpr std::int64_t mul_shift_signed(std::int64_t a,
                                                               std::int64_t b) noexcept {
  static_assert(kShift >= 1 && kShift <= 64, "the rounding constant is one 64-bit word");
#if EBIKE_FIXED_NATIVE_WIDE
  constexpr auto kMax = static_cast<std::int64_t>(kWideMax);
  __extension__ using NativeI128 = __int128;
  const NativeI128 p = static_cast<NativeI128>(a) * b;
  const auto sign = static_cast<std::int64_t>(p >> 64) >> 63;  // -1 where p < 0
  // 2^(k-1) - 1 or 2^(k-1), in uint64 (wrapping: k = 64 too), zero-extended.
  const std::uint64_t round = (std::uint64_t{1} << (kShift - 1)) + static_cast<std::uint64_t>(sign);
  const NativeI128 q = (p + static_cast<NativeI128>(round)) >> kShift;
  // q fits 64 bits iff its high word is the sign extension of its low word; otherwise +-kMax
  // by the sign of q, and the max() maps -2^63 (fitting, or the negative saturation) to -kMax.
  const auto lo = static_cast<std::int64_t>(q);
  const auto hi = static_cast<std::int64_t>(q >> 64);
  const std::int64_t r = hi == (lo >> 63) ? lo : (kMax ^ (hi >> 63));
  return r < -kMax ? -kMax : r;
#else
  const std::uint64_t ua =
      a < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(a) : static_cast<std::uint64_t>(a);
  const std::uint64_t ub =
      b < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(b) : static_cast<std::uint64_t>(b);
  const auto r = static_cast<std::int64_t>(mul_shift_mag(ua, ub, kShift));
  return ((a < 0) != (b < 0)) ? -r : r;
#endif
}

}  // namespace ebike::fixed::detail
