// Sine and cosine of a BinaryAngle, in Q1_30.
//
// Conventions
// - Input: BinaryAngle (one turn = 2^32 counts), exact; output Q1_30 in [-1, 1] (1.0 = 2^30 raw,
//   representable because Q1_30 reaches 2 - 2^-30).
// - Method: the angle is reduced without error to an octant position m in [0, 2^29] (the
//   octant boundaries are exact binary fractions of a turn), then sin or cos of
//   pi/4 * m / 2^29 is evaluated as a Taylor polynomial (sin to t^13, cos to t^14; truncation
//   < 2e-14) by Horner's rule in unsigned Q1.63 with 64 x 64 -> 128-bit products from 32-bit
//   limbs, and rounded once to Q1_30 (to nearest). Coefficients are computed at compile time
//   from an integer constant of pi; no table, no floating point, no mutable state.
// - Exact identities by construction: sin(-a) == -sin(a), cos(a) == sin(a + quarter turn),
//   sin(0) == 0, sin(quarter) == 1, sin(half) == 0 (bit-exact).
// - Accuracy (tests/fixed/trig_test.cpp, 2^20-point sweep at every 2^12-th count, 2^20 points
//   at odd offsets between them, 200k random angles and exhaustive neighbourhoods of the
//   octant boundaries, against long double sinl/cosl): max error 0.50002 LSB of Q1_30
//   (4.66e-10 abs), i.e. correctly rounded except within 2e-5 LSB of a rounding boundary.
#pragma once

#include <array>
#include <cstdint>

#include "ebike/fixed/angle.hpp"
#include "ebike/fixed/q.hpp"
#include "ebike/fixed/wide.hpp"

namespace ebike::fixed {

namespace detail {

// pi / 4 in unsigned Q1.63: round(pi * 2^61).
inline constexpr std::uint64_t kPiOver4Q63 = 0x6487ED5110B4611AULL;
inline constexpr std::uint64_t kOneQ63 = std::uint64_t{1} << 63;

// |coefficients| of sin(pi/4 t) = sum (-1)^k s_k t^(2k+1), s_k = (pi/4)^(2k+1) / (2k+1)!.
inline constexpr std::array<std::uint64_t, 7> kSinCoefficients = [] {
  std::array<std::uint64_t, 7> c{};
  const std::uint64_t p2 = mul_q63(kPiOver4Q63, kPiOver4Q63);
  c[0] = kPiOver4Q63;
  for (std::size_t k = 1; k < c.size(); ++k) {
    c[k] = mul_q63(c[k - 1], p2) / ((2 * k) * (2 * k + 1));
  }
  return c;
}();

// |coefficients| of cos(pi/4 t) = sum (-1)^k c_k t^(2k), c_k = (pi/4)^(2k) / (2k)!.
inline constexpr std::array<std::uint64_t, 8> kCosCoefficients = [] {
  std::array<std::uint64_t, 8> c{};
  const std::uint64_t p2 = mul_q63(kPiOver4Q63, kPiOver4Q63);
  c[0] = kOneQ63;
  for (std::size_t k = 1; k < c.size(); ++k) {
    c[k] = mul_q63(c[k - 1], p2) / ((2 * k - 1) * (2 * k));
  }
  return c;
}();

inline constexpr std::uint32_t kOctant = std::uint32_t{1} << 29;
inline constexpr std::uint32_t kQuadrant = std::uint32_t{1} << 30;

// sin(pi/4 * m / 2^29) in Q1.63u for m in [0, 2^29]. The alternating Horner terms stay
// positive (each |s_k| exceeds z * |s_(k+1)| for z <= 1), so unsigned arithmetic suffices.
constexpr std::uint64_t sin_octant(std::uint32_t m) noexcept {
  const std::uint64_t t = std::uint64_t{m} << 34;  // m / 2^29 in Q1.63, exact
  const std::uint64_t z = mul_q63(t, t);
  std::uint64_t h = kSinCoefficients[6];
  for (std::size_t k = 6; k-- > 0;) h = kSinCoefficients[k] - mul_q63(z, h);
  return mul_q63(t, h);
}

// cos(pi/4 * m / 2^29) in Q1.63u for m in [0, 2^29].
constexpr std::uint64_t cos_octant(std::uint32_t m) noexcept {
  const std::uint64_t t = std::uint64_t{m} << 34;
  const std::uint64_t z = mul_q63(t, t);
  std::uint64_t h = kCosCoefficients[7];
  for (std::size_t k = 7; k-- > 1;) h = kCosCoefficients[k] - mul_q63(z, h);
  return kOneQ63 - mul_q63(z, h);
}

// sin(pi/2 * p / 2^30) in Q1.63u for p in [0, 2^30]; the upper octant uses cos of the
// complement so the polynomial argument never exceeds pi/4.
constexpr std::uint64_t sin_quadrant(std::uint32_t p) noexcept {
  return p <= kOctant ? sin_octant(p) : cos_octant(kQuadrant - p);
}

}  // namespace detail

// sin(a) rounded to nearest Q1_30.
constexpr Q1_30 sin(BinaryAngle a) noexcept {
  const std::uint32_t u = a.raw();
  const std::uint32_t quadrant = u >> 30;
  const std::uint32_t p = u & (detail::kQuadrant - 1U);
  // Odd quadrants mirror the position, the upper half turn negates.
  const std::uint64_t v =
      (quadrant & 1U) != 0U ? detail::sin_quadrant(detail::kQuadrant - p) : detail::sin_quadrant(p);
  const auto r = static_cast<std::int32_t>((v + (std::uint64_t{1} << 32)) >> 33);  // <= 2^30
  return Q1_30::from_raw((quadrant & 2U) != 0U ? -r : r);
}

// cos(a) == sin(a + quarter turn), bit-exact.
constexpr Q1_30 cos(BinaryAngle a) noexcept {
  return sin(a + BinaryAngle::from_raw(detail::kQuadrant));
}

struct SinCos {
  Q1_30 sin;
  Q1_30 cos;
};

// Both at once (same values as sin(a) and cos(a)); for Park/Clarke-style transforms.
constexpr SinCos sincos(BinaryAngle a) noexcept { return SinCos{sin(a), cos(a)}; }

}  // namespace ebike::fixed
