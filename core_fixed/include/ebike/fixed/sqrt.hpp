// Square root of Q-format numbers, correctly rounded.
//
// Conventions
// - sqrt(x) keeps the format; sqrt<Out>(x) names the result format. The result is the exact
//   square root rounded to nearest (ties away from zero, i.e. up; a tie can only occur when
//   Out has fewer fraction bits than half of x's), saturated to Out::max().
// - sqrt of a negative number is 0 (not NaN, not a trap): in a controller a negative radicand
//   is a rounding artefact of a quantity that is >= 0 in exact arithmetic.
// - Method: integer square root with remainder (two bits per step, at most 32 steps, 64-bit
//   only) of raw * 2^(2 F_out - F_in); round up when remainder > root, i.e. when
//   n >= (root + 1/2)^2.
// - Accuracy (tests/fixed/sqrt_test.cpp, exhaustive on [0, 2^20] raw and random sweeps for
//   several format pairs, perfect squares +-1, against an exact 128-bit reference):
//   correctly rounded in every case, max error 0.5 LSB.
#pragma once

#include <cstdint>

#include "ebike/fixed/q.hpp"

namespace ebike::fixed {

namespace detail {

struct SqrtRem {
  std::uint64_t root;       // floor(sqrt(n))
  std::uint64_t remainder;  // n - root^2, in [0, 2 root]
};

constexpr SqrtRem isqrt(std::uint64_t n) noexcept {
  std::uint64_t root = 0;
  std::uint64_t rem = n;
  std::uint64_t bit = std::uint64_t{1} << 62;
  while (bit > n) bit >>= 2;
  while (bit != 0) {
    if (rem >= root + bit) {
      rem -= root + bit;
      root = (root >> 1) + bit;
    } else {
      root >>= 1;
    }
    bit >>= 2;
  }
  return SqrtRem{root, rem};
}

}  // namespace detail

template <QFormat Out, int I, int F>
constexpr Out sqrt(Q<I, F> x) noexcept {
  if (x.raw() <= 0) return Out{};
  const auto raw = static_cast<std::uint64_t>(x.raw());
  // Out raw = sqrt(raw / 2^F) * 2^F_out = sqrt(raw * 2^e).
  constexpr int e = 2 * Out::frac_bits - F;  // in [-31, 62]
  std::uint64_t r = 0;
  if constexpr (e >= 0) {
    if constexpr (e > 0) {
      if ((raw >> (64 - e)) != 0) return Out::max();  // n >= 2^64: root >= 2^32
    }
    const detail::SqrtRem s = detail::isqrt(raw << e);
    r = s.root + (s.remainder > s.root ? 1U : 0U);
  } else {
    // sqrt(raw / 2^k) = sqrt(raw * 2^(2j - k)) / 2^j with 2j - k in {0, 1}; rounding the
    // floor of the root is exact: round(a / 2^j) == (floor(a) + 2^(j-1)) >> j.
    constexpr int k = -e;
    constexpr int j = (k + 1) / 2;
    const detail::SqrtRem s = detail::isqrt(raw << (2 * j - k));
    r = (s.root + (std::uint64_t{1} << (j - 1))) >> j;
  }
  return Out::from_raw(static_cast<std::int64_t>(r));  // r < 2^32: from_raw saturates
}

template <int I, int F>
constexpr Q<I, F> sqrt(Q<I, F> x) noexcept {
  return sqrt<Q<I, F>>(x);
}

}  // namespace ebike::fixed
