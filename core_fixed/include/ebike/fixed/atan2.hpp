// Four-quadrant arctangent of two same-format Q numbers.
//
// Conventions
// - atan2(y, x) -> BinaryAngle: the direction of (x, y), counter-clockwise from +x, one turn =
//   2^32 counts, rounded to the nearest count (1 count = 1.46e-9 rad).
// - atan2_radians<Out>(y, x) -> Q in radians in (-pi, pi], rounded to nearest Out LSB; Out needs
//   at least 2 integer bits to hold pi (Q2_29: LSB 1.86e-9 rad), otherwise it saturates.
// - Both operands must have the same format (the format cancels in the ratio); mixing formats
//   does not compile.
// - Defined everywhere: atan2(0, 0) == 0; (0, x>0) -> 0; (y>0, 0) -> +pi/2 (quarter turn);
//   (0, x<0) -> +pi (half turn); (y<0, 0) -> -pi/2 (three quarter turns). Angles are sign-
//   symmetric bit-exactly: atan2(-y, x) == -atan2(y, x).
// - Method: exact octant reduction on |x|, |y|; the pair is normalised (shifted left together)
//   so even a 1-LSB radius keeps 60 significant bits; 22 CORDIC vectoring steps (shifts and
//   adds, 64-bit) with an arctangent table in Q1.62 computed at compile time from an integer
//   series; the remaining angle (< 2^-21 rad) is taken as y/x by one 64-bit division.
// - Accuracy (tests/fixed/atan2_test.cpp, all octants, radii 1 LSB .. full scale in every
//   binade, exhaustive |x|, |y| <= 64, axes, diagonals, against long double atan2l):
//   BinaryAngle max error 7.32e-10 rad (0.5 count + 1e-13); atan2_radians<Q2_29> max error
//   9.32e-10 rad (0.5 LSB). Required was 1e-6 rad.
#pragma once

#include <array>
#include <bit>
#include <cstdint>

#include "ebike/fixed/angle.hpp"
#include "ebike/fixed/q.hpp"
#include "ebike/fixed/wide.hpp"

namespace ebike::fixed {

namespace detail {

inline constexpr int kCordicSteps = 22;
// Radians in unsigned Q1.62 (value = raw / 2^62).
inline constexpr std::uint64_t kPiQ62 = 0xC90FDAA22168C235ULL;         // round(pi * 2^62)
inline constexpr std::uint64_t kHalfPiQ62 = 0x6487ED5110B4611AULL;     // round(pi/2 * 2^62)
inline constexpr std::uint64_t kQuarterPiQ62 = 0x3243F6A8885A308DULL;  // round(pi/4 * 2^62)
inline constexpr std::uint64_t kTwoOverPiQ64 = 0xA2F9836E4E44152AULL;  // round(2/pi * 2^64)

// atan(2^-i) in Q1.62 for the CORDIC steps: atan(1) is pi/4; for i >= 1 the series
// sum (-1)^k 2^(-i(2k+1)) / (2k+1) is summed in Q0.64 (each term truncated, < 2^-59 in total).
inline constexpr std::array<std::int64_t, kCordicSteps> kAtanTable = [] {
  std::array<std::int64_t, kCordicSteps> table{};
  table[0] = static_cast<std::int64_t>(kQuarterPiQ62);
  for (int i = 1; i < kCordicSteps; ++i) {
    std::uint64_t sum = 0;
    for (int k = 0;; ++k) {
      const int e = i * (2 * k + 1);
      if (e >= 64) break;
      const std::uint64_t term =
          (std::uint64_t{1} << (64 - e)) / static_cast<std::uint64_t>(2 * k + 1);
      if (term == 0) break;
      sum = (k % 2 == 0) ? sum + term : sum - term;
    }
    table[static_cast<std::size_t>(i)] = static_cast<std::int64_t>((sum + 2U) >> 2);
  }
  return table;
}();

// atan(y / x) in Q1.62 rad for 0 <= y <= x, 0 < x < 2^32.
constexpr std::uint64_t atan_octant(std::uint64_t x, std::uint64_t y) noexcept {
  if (y == 0) return 0;
  if (y == x) return kQuarterPiQ62;
  // Normalise x into [2^60, 2^61): with the CORDIC gain (1.647) and |v| <= sqrt(2) x the
  // working values stay below 2^62.3, so int64 never overflows.
  const int shift = std::countl_zero(x) - 3;
  auto xs = static_cast<std::int64_t>(x << shift);
  auto ys = static_cast<std::int64_t>(y << shift);
  std::int64_t z = 0;
  for (int i = 0; i < kCordicSteps; ++i) {
    const std::int64_t dx = ys >> i;  // arithmetic shift (C++20)
    const std::int64_t dy = xs >> i;
    if (ys >= 0) {
      xs += dx;
      ys -= dy;
      z += kAtanTable[static_cast<std::size_t>(i)];
    } else {
      xs -= dx;
      ys += dy;
      z -= kAtanTable[static_cast<std::size_t>(i)];
    }
  }
  // Remaining angle phi: |phi| <= atan(2^-(N-1)), so atan(ys/xs) = ys/xs - O(2^-63) rad.
  // |ys| < xs * 2^-(N-1) < 2^(64-N): shifting it by N-1 fits; xs >= 2^60 keeps >= N-3 bits of
  // the divisor, so the quotient's error is < 2^-(2N-4) rad.
  const std::uint64_t num = unsigned_magnitude(ys) << (kCordicSteps - 1);
  const std::uint64_t den = static_cast<std::uint64_t>(xs) >> (63 - kCordicSteps);
  const auto u = static_cast<std::int64_t>(num / den);
  z += ys < 0 ? -u : u;
  if (z < 0) z = 0;
  if (z > static_cast<std::int64_t>(kQuarterPiQ62)) z = static_cast<std::int64_t>(kQuarterPiQ62);
  return static_cast<std::uint64_t>(z);
}

struct DirectionParts {
  std::uint64_t first_quadrant_q62;  // angle of (|x|, |y|) in [0, pi/2], Q1.62 rad
  bool x_negative;
  bool y_negative;
};

constexpr DirectionParts direction(std::int32_t y, std::int32_t x) noexcept {
  const std::uint64_t ax = unsigned_magnitude(x);
  const std::uint64_t ay = unsigned_magnitude(y);
  std::uint64_t phi = 0;
  if (ax == 0 && ay == 0) {
    phi = 0;
  } else if (ay <= ax) {
    phi = atan_octant(ax, ay);
  } else {
    phi = kHalfPiQ62 - atan_octant(ay, ax);  // mirror about the diagonal
  }
  return DirectionParts{phi, x < 0, y < 0};
}

}  // namespace detail

template <int I, int F>
constexpr BinaryAngle atan2(Q<I, F> y, Q<I, F> x) noexcept {
  const detail::DirectionParts d = detail::direction(y.raw(), x.raw());
  // rad Q1.62 -> turns * 2^64: multiply by 4 / (2 pi) = 2 / pi. <= 2^62 (quarter turn).
  const std::uint64_t turns64 = detail::mul_hi(d.first_quadrant_q62, detail::kTwoOverPiQ64);
  // Round to counts before the mirrorings, so they are exact and the result sign-symmetric.
  auto counts = static_cast<std::uint32_t>((turns64 + (std::uint64_t{1} << 31)) >> 32);
  if (d.x_negative) counts = (std::uint32_t{1} << 31) - counts;
  if (d.y_negative) counts = 0U - counts;
  return BinaryAngle::from_raw(counts);
}

template <QFormat Out, int I, int F>
constexpr Out atan2_radians(Q<I, F> y, Q<I, F> x) noexcept {
  const detail::DirectionParts d = detail::direction(y.raw(), x.raw());
  const std::uint64_t mag =
      d.x_negative ? detail::kPiQ62 - d.first_quadrant_q62 : d.first_quadrant_q62;
  const int shift = 62 - Out::frac_bits;  // >= 31
  std::uint64_t r = (mag >> shift) + ((mag >> (shift - 1)) & 1U);
  if (r > static_cast<std::uint64_t>(detail::kRawMax))
    r = static_cast<std::uint64_t>(detail::kRawMax);
  const auto s = static_cast<std::int64_t>(r);
  return Out::from_raw(d.y_negative ? -s : s);
}

}  // namespace ebike::fixed
