// Portable wide-integer helpers for the math kernels: a 64 x 64 -> 128-bit product built from
// 32-bit limbs (no __int128, so it compiles for 32-bit Cortex-M0+ and any other target).
//
// Conventions
// - "Q1.63u" below is an unsigned 64-bit word with value raw / 2^63, range [0, 2).
// - mul_q63 rounds to nearest (ties up); the kernels only use it on values in [0, 1], whose
//   products also lie in [0, 1], so it never overflows there.
#pragma once

#include <cstdint>

namespace ebike::fixed::detail {

struct U128 {
  std::uint64_t hi;
  std::uint64_t lo;
};

// Exact 128-bit product of two 64-bit words from four 32 x 32 -> 64 partial products.
constexpr U128 mul_wide(std::uint64_t a, std::uint64_t b) noexcept {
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

}  // namespace ebike::fixed::detail
