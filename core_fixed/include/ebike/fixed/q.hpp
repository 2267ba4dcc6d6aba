// Q-format fixed-point numbers whose format is part of the type.
//
// Conventions
// - Q<I, F>: a signed 32-bit word with I integer bits, F fraction bits and a sign bit
//   (I + F == 31). Value = raw / 2^F. One LSB = 2^-F.
// - The range is symmetric: [-(2^31 - 1), 2^31 - 1] LSB. The raw word -2^31 is never produced,
//   so negation cannot overflow and mul(-a, b) == -mul(a, b) holds everywhere, saturated or not.
// - Every operation saturates to that range; nothing wraps and nothing returns a sentinel.
// - Rounding is to nearest, ties away from zero (sign-symmetric), for multiply, cast and divide.
// - Mixing two formats in +, -, *, / or a comparison does not compile: convert with q_cast<>
//   or name the result format with mul<Out>(a, b) / div<Out>(a, b).
// - Literals: Q<I, F>{1.25} is consteval: rounded to nearest at compile time, and a literal
//   out of range is a compile error. No floating point reaches the object code.
// - Intermediates are 64-bit: a product of two words is exact before it is rounded.
// - Accuracy (tests/fixed/q_test.cpp, exact 128-bit references, 7 format triples): *, mul<Out>,
//   /, q_cast<Out> and literals are correctly rounded: max error 0.5 LSB of the result.
// - Division semantics (x / 0 saturates with the sign of x, 0 / 0 == 0): see divide.hpp.
#pragma once

#include <compare>
#include <concepts>
#include <cstdint>
#include <limits>
#include <type_traits>

namespace ebike::fixed {

template <int IntBits, int FracBits>
class Q;

namespace detail {

inline constexpr std::int64_t kRawMax = std::numeric_limits<std::int32_t>::max();

// Saturate a wide value to the symmetric 32-bit range.
constexpr std::int32_t saturate(std::int64_t v) noexcept {
  if (v > kRawMax) return static_cast<std::int32_t>(kRawMax);
  if (v < -kRawMax) return static_cast<std::int32_t>(-kRawMax);
  return static_cast<std::int32_t>(v);
}

// Shift a wide value right by `shift` bits (left when negative), rounding to nearest with
// ties away from zero, then saturate. The rounding is applied to the magnitude so that it
// is sign-symmetric: rescale(-v) == -rescale(v).
constexpr std::int32_t rescale(std::int64_t v, int shift) noexcept {
  if (shift <= 0) {
    const int left = -shift;
    if (v == 0) return 0;
    if (left >= 32)
      return v > 0 ? static_cast<std::int32_t>(kRawMax) : static_cast<std::int32_t>(-kRawMax);
    const std::int64_t limit = kRawMax >> left;
    if (v > limit) return static_cast<std::int32_t>(kRawMax);
    if (v < -limit) return static_cast<std::int32_t>(-kRawMax);
    return static_cast<std::int32_t>(v * (std::int64_t{1} << left));
  }
  const bool negative = v < 0;
  // |INT64_MIN| is representable as uint64.
  const std::uint64_t magnitude =
      negative ? std::uint64_t{0} - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
  std::uint64_t rounded = 0;
  if (shift >= 64) {
    rounded = 0;
  } else {
    const std::uint64_t half = std::uint64_t{1} << (shift - 1);
    // magnitude + half cannot overflow: magnitude <= 2^63.
    rounded = (magnitude + half) >> shift;
  }
  if (rounded > static_cast<std::uint64_t>(kRawMax)) rounded = static_cast<std::uint64_t>(kRawMax);
  const auto r = static_cast<std::int64_t>(rounded);
  return static_cast<std::int32_t>(negative ? -r : r);
}

// Magnitude of the quotient n * 2^shift / d, rounded to nearest (ties up: the caller applies the
// sign, which makes the rounding ties-away-from-zero) and saturated to kRawMax.
// Preconditions: n < 2^32, 0 < d < 2^32, -31 <= shift <= 62. Only 64-bit integer operations:
// the numerator n * 2^shift can need 94 bits, so for shift > 32 the quotient is produced by long
// division in two steps (each step shifts a remainder < d < 2^32 by <= 32 bits, which fits).
constexpr std::uint64_t divide_magnitude(std::uint64_t n, int shift, std::uint64_t d) noexcept {
  const auto raw_max = static_cast<std::uint64_t>(kRawMax);
  std::uint64_t q = 0;
  std::uint64_t r = 0;
  if (shift <= 0) {
    // d * 2^-shift < 2^63: one exact division.
    const std::uint64_t dd = d << (-shift);
    q = n / dd;
    r = n % dd;
    if (r >= dd - r) ++q;  // 2r >= dd without overflowing
    return q > raw_max ? raw_max : q;
  }
  const int first = shift < 32 ? shift : 32;
  const std::uint64_t num = n << first;
  q = num / d;
  r = num % d;
  const int rest = shift - first;  // 0..30
  if (rest > 0) {
    if (q > (raw_max >> rest)) return raw_max;  // the truncated quotient already exceeds the range
    const std::uint64_t rs = r << rest;         // r < 2^32, rest <= 30: fits
    q = (q << rest) + rs / d;
    r = rs % d;
  }
  if (r >= d - r) ++q;
  return q > raw_max ? raw_max : q;
}

// |v| as an unsigned 64-bit value; valid for every int64 including the minimum.
constexpr std::uint64_t unsigned_magnitude(std::int64_t v) noexcept {
  return v < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
}

// Signed rounded quotient a * 2^shift / b of two raw words, saturated; b == 0 saturates with the
// sign of a, and 0 / 0 is 0 (a controller must never trap; see docs/fixed-point.md).
constexpr std::int32_t divide_raw(std::int32_t a, std::int32_t b, int shift) noexcept {
  if (b == 0) {
    if (a == 0) return 0;
    return a > 0 ? static_cast<std::int32_t>(kRawMax) : static_cast<std::int32_t>(-kRawMax);
  }
  const bool negative = (a < 0) != (b < 0);
  const std::uint64_t q = divide_magnitude(unsigned_magnitude(a), shift, unsigned_magnitude(b));
  const auto r = static_cast<std::int32_t>(q);  // q <= kRawMax
  return negative ? -r : r;
}

template <class T>
struct IsQ : std::false_type {};
template <int I, int F>
struct IsQ<Q<I, F>> : std::true_type {};

}  // namespace detail

template <class T>
concept QFormat = detail::IsQ<T>::value;

template <int IntBits, int FracBits>
class Q {
  static_assert(IntBits >= 0 && FracBits >= 0 && IntBits + FracBits == 31,
                "Q<I, F> is a signed 32-bit word: I + F must be 31");

 public:
  using rep = std::int32_t;
  static constexpr int int_bits = IntBits;
  static constexpr int frac_bits = FracBits;

  constexpr Q() noexcept = default;

  // Compile-time literal: rounds to nearest (ties away from zero); out of range fails to compile.
  consteval explicit Q(long double value) : raw_(literal_raw(value)) {}

  static constexpr Q from_raw(std::int64_t raw) noexcept {
    return Q(detail::saturate(raw), RawTag{});
  }
  static constexpr Q from_int(std::int64_t whole) noexcept {
    return Q(detail::rescale(whole, -FracBits), RawTag{});
  }
  static constexpr Q max() noexcept { return from_raw(detail::kRawMax); }
  static constexpr Q min() noexcept { return from_raw(-detail::kRawMax); }
  static constexpr Q lsb() noexcept { return from_raw(1); }
  static constexpr Q zero() noexcept { return Q{}; }
  static constexpr Q one() noexcept { return from_int(1); }

  [[nodiscard]] constexpr rep raw() const noexcept { return raw_; }

  constexpr Q operator-() const noexcept { return Q(-raw_, RawTag{}); }
  constexpr Q operator+() const noexcept { return *this; }
  friend constexpr Q operator+(Q a, Q b) noexcept {
    return from_raw(std::int64_t{a.raw_} + std::int64_t{b.raw_});
  }
  friend constexpr Q operator-(Q a, Q b) noexcept {
    return from_raw(std::int64_t{a.raw_} - std::int64_t{b.raw_});
  }
  // Same-format product and quotient; for other formats use mul<Out> / div<Out>.
  friend constexpr Q operator*(Q a, Q b) noexcept {
    return Q(detail::rescale(std::int64_t{a.raw_} * std::int64_t{b.raw_}, FracBits), RawTag{});
  }
  // Rounded to nearest (ties away from zero), saturated; x / 0 saturates with the sign of x
  // and 0 / 0 == 0 (the same rules as div<Out> in divide.hpp).
  friend constexpr Q operator/(Q a, Q b) noexcept {
    return Q(detail::divide_raw(a.raw_, b.raw_, FracBits), RawTag{});
  }
  constexpr Q& operator+=(Q o) noexcept { return *this = *this + o; }
  constexpr Q& operator-=(Q o) noexcept { return *this = *this - o; }
  constexpr Q& operator*=(Q o) noexcept { return *this = *this * o; }
  constexpr Q& operator/=(Q o) noexcept { return *this = *this / o; }

  friend constexpr bool operator==(Q a, Q b) noexcept = default;
  friend constexpr auto operator<=>(Q a, Q b) noexcept = default;

  // Host-side conversions for tests, configuration and telemetry. They are inline and emit
  // no code unless called; production objects of core_fixed never call them.
  [[nodiscard]] constexpr double to_double() const noexcept {
    return static_cast<double>(raw_) / static_cast<double>(std::int64_t{1} << FracBits);
  }

 private:
  struct RawTag {};
  constexpr Q(rep raw, RawTag) noexcept : raw_(raw) {}

  static void q_literal_out_of_range() noexcept {}
  static consteval rep literal_raw(long double value) {
    long double scaled = value;
    for (int i = 0; i < FracBits; ++i) scaled *= 2.0L;
    const bool negative = scaled < 0.0L;
    const long double magnitude = negative ? -scaled : scaled;
    if (magnitude > static_cast<long double>(detail::kRawMax) + 0.5L) {
      // A compile error: a consteval function cannot call a non-constexpr one. Not a throw,
      // so that the header builds with -fno-exceptions (the Cortex-M firmware builds).
      q_literal_out_of_range();
    }
    auto whole = static_cast<std::int64_t>(magnitude + 0.5L);
    if (whole > detail::kRawMax) whole = detail::kRawMax;
    return static_cast<rep>(negative ? -whole : whole);
  }

  rep raw_ = 0;
};

// Explicit format conversion: round to nearest (ties away from zero), saturate.
template <QFormat Out, int I, int F>
constexpr Out q_cast(Q<I, F> x) noexcept {
  return Out::from_raw(detail::rescale(std::int64_t{x.raw()}, F - Out::frac_bits));
}

// Product of any two formats, rounded once to the named output format and saturated.
// The 64-bit product of two 31-bit magnitudes is exact, so the error is <= 0.5 LSB of Out.
template <QFormat Out, int IA, int FA, int IB, int FB>
constexpr Out mul(Q<IA, FA> a, Q<IB, FB> b) noexcept {
  return Out::from_raw(
      detail::rescale(std::int64_t{a.raw()} * std::int64_t{b.raw()}, FA + FB - Out::frac_bits));
}

template <int I, int F>
constexpr Q<I, F> abs(Q<I, F> x) noexcept {
  return x.raw() < 0 ? -x : x;
}

template <int I, int F>
constexpr Q<I, F> clamp(Q<I, F> x, Q<I, F> lo, Q<I, F> hi) noexcept {
  return x < lo ? lo : (hi < x ? hi : x);
}

template <int I, int F>
constexpr Q<I, F> min(Q<I, F> a, Q<I, F> b) noexcept {
  return b < a ? b : a;
}

template <int I, int F>
constexpr Q<I, F> max(Q<I, F> a, Q<I, F> b) noexcept {
  return a < b ? b : a;
}

// Common formats. The names say the format; the aliases in numerics.hpp say the quantity.
using Q1_30 = Q<1, 30>;
using Q0_31 = Q<0, 31>;
using Q2_29 = Q<2, 29>;
using Q8_23 = Q<8, 23>;
using Q16_15 = Q<16, 15>;

}  // namespace ebike::fixed
