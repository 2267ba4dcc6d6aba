// Portable exact signed 128-bit integer for the fixed-point tests' exact references.
//
// Conventions
// - Two's complement in two uint64 limbs (hi_, lo_); value = signed(hi_) * 2^64 + lo_.
// - Semantics follow the compiler's native 128-bit integer where that is defined: + - * wrap
//   modulo 2^128 (where the native type's overflow would be undefined), / truncates toward
//   zero, % takes the sign of the dividend, >> is arithmetic, << is defined for 0 <= n < 128.
// - Built only from uint64 arithmetic (the 64 x 64 -> 128 product from 32-bit limbs), so the
//   same references compile for 32-bit ARM (armhf), which has no native 128-bit integer; the
//   cross tests (tests/cross/cross_tests.cmake) then run tests/fixed there too.
// - Test-only, never used by code under test. Speed matters only in the reference loops of
//   q_test, divide_test and sqrt_test: / has 64-bit and 32-bit-divisor fast paths, and the
//   small operators are [[gnu::always_inline]] because CI builds the tests at -O0 with ASan and
//   UBSan, where a call per limb operation made those loops up to 2.5x slower than with the
//   native type (measured; inlined, 1.5x to 1.9x).
#pragma once

#include <cmath>
#include <compare>
#include <concepts>
#include <cstdint>
#include <ostream>
#include <string>

namespace ebike::fixed::test {

namespace detail {

struct Limbs {
  std::uint64_t hi;
  std::uint64_t lo;
};

inline constexpr std::uint64_t kLow32 = 0xFFFFFFFFULL;

// Exact 64 x 64 -> 128 product from four 32 x 32 -> 64 partial products.
[[gnu::always_inline]] constexpr Limbs mul_64x64(std::uint64_t a, std::uint64_t b) {
  const std::uint64_t a0 = a & kLow32;
  const std::uint64_t a1 = a >> 32;
  const std::uint64_t b0 = b & kLow32;
  const std::uint64_t b1 = b >> 32;
  const std::uint64_t p00 = a0 * b0;
  const std::uint64_t p01 = a0 * b1;
  const std::uint64_t p10 = a1 * b0;
  const std::uint64_t p11 = a1 * b1;
  // Three terms below 2^32 each: the sum cannot carry out of 64 bits.
  const std::uint64_t mid = (p00 >> 32) + (p01 & kLow32) + (p10 & kLow32);
  return Limbs{p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32), (mid << 32) | (p00 & kLow32)};
}

[[gnu::always_inline]] constexpr int leading_zeros(Limbs v) {
  int n = 0;
  std::uint64_t w = v.hi;
  if (w == 0) {
    n = 64;
    w = v.lo;
    if (w == 0) return 128;
  }
  while ((w >> 63) == 0) {
    w <<= 1;
    ++n;
  }
  return n;
}

[[gnu::always_inline]] constexpr bool less(Limbs a, Limbs b) {
  return a.hi != b.hi ? a.hi < b.hi : a.lo < b.lo;
}

[[gnu::always_inline]] constexpr Limbs sub(Limbs a, Limbs b) {
  return Limbs{a.hi - b.hi - (a.lo < b.lo ? 1U : 0U), a.lo - b.lo};
}

[[gnu::always_inline]] constexpr Limbs shl(Limbs v, int n) {
  if (n == 0) return v;
  if (n >= 64) return Limbs{v.lo << (n - 64), 0};
  return Limbs{(v.hi << n) | (v.lo >> (64 - n)), v.lo << n};
}

[[gnu::always_inline]] constexpr Limbs shr(Limbs v, int n) {  // logical
  if (n == 0) return v;
  if (n >= 64) return Limbs{0, v.hi >> (n - 64)};
  return Limbs{v.hi >> n, (v.lo >> n) | (v.hi << (64 - n))};
}

struct DivMod {
  Limbs quotient;
  Limbs remainder;
};

// Unsigned n / d, d != 0. Three paths, all exact: both words fit in 64 bits (native); a divisor
// below 2^32 (schoolbook over the dividend's four 32-bit limbs: each partial dividend
// remainder * 2^32 + limb < d * 2^32 <= 2^64 fits a uint64); otherwise shift-subtract over
// only the quotient's possible bits (d >= 2^32, so the quotient has at most 96 of them).
constexpr DivMod udivmod(Limbs n, Limbs d) {
  if (n.hi == 0 && d.hi == 0) return DivMod{{0, n.lo / d.lo}, {0, n.lo % d.lo}};
  if (d.hi == 0 && d.lo <= kLow32) {
    const std::uint64_t dv = d.lo;
    const std::uint64_t limbs[4] = {n.hi >> 32, n.hi & kLow32, n.lo >> 32, n.lo & kLow32};
    std::uint64_t q[4] = {0, 0, 0, 0};
    std::uint64_t r = 0;
    for (int i = 0; i < 4; ++i) {
      const std::uint64_t cur = (r << 32) | limbs[i];
      q[i] = cur / dv;
      r = cur % dv;
    }
    return DivMod{{(q[0] << 32) | q[1], (q[2] << 32) | q[3]}, {0, r}};
  }
  if (less(n, d)) return DivMod{{0, 0}, n};
  const int shift = leading_zeros(d) - leading_zeros(n);
  Limbs dd = shl(d, shift);
  Limbs q{0, 0};
  for (int i = shift; i >= 0; --i) {
    if (!less(n, dd)) {
      n = sub(n, dd);
      q = Limbs{q.hi | (i >= 64 ? std::uint64_t{1} << (i - 64) : 0U),
                q.lo | (i < 64 ? std::uint64_t{1} << i : 0U)};
    }
    dd = shr(dd, 1);
  }
  return DivMod{q, n};
}

}  // namespace detail

class Int128 {
 public:
  constexpr Int128() = default;
  // Implicit, like the integer promotions of a native type: the references mix Int128 with
  // int32/int64 operands (2 * m, p * raw, v > kRawMax).
  [[gnu::always_inline]] constexpr Int128(std::int64_t v)  // NOLINT(google-explicit-constructor)
      : hi_(v < 0 ? ~std::uint64_t{0} : 0U), lo_(static_cast<std::uint64_t>(v)) {}

  [[gnu::always_inline]] static constexpr Int128 from_limbs(std::uint64_t hi, std::uint64_t lo) {
    Int128 r;
    r.hi_ = hi;
    r.lo_ = lo;
    return r;
  }
  static constexpr Int128 max() { return from_limbs(~std::uint64_t{0} >> 1, ~std::uint64_t{0}); }
  static constexpr Int128 min() { return from_limbs(std::uint64_t{1} << 63, 0); }

  constexpr std::uint64_t hi() const { return hi_; }
  constexpr std::uint64_t lo() const { return lo_; }
  [[gnu::always_inline]] constexpr bool is_negative() const { return (hi_ >> 63) != 0; }

  // Truncating conversion to an integer type (the low bits, as a native cast would keep).
  template <std::integral T>
  explicit constexpr operator T() const {
    if constexpr (std::same_as<T, bool>) {
      return (hi_ | lo_) != 0;
    } else {
      return static_cast<T>(lo_);  // modulo 2^N: defined for signed T since C++20
    }
  }
  // Exact when |v| < 2^LDBL_MANT_DIG (2^64 on x86-64, 2^113 on aarch64, 2^53 on armhf):
  // then both limbs and the sum are representable. Above, at most two roundings of half an
  // ulp (the high limb's cast, then the sum; the scaling by 2^64 is exact): within 1 ulp.
  explicit operator long double() const {
    const detail::Limbs m = magnitude();
    const long double v =
        std::ldexp(static_cast<long double>(m.hi), 64) + static_cast<long double>(m.lo);
    return is_negative() ? -v : v;
  }

  [[gnu::always_inline]] friend constexpr Int128 operator+(Int128 a, Int128 b) {
    const std::uint64_t lo = a.lo_ + b.lo_;
    return from_limbs(a.hi_ + b.hi_ + (lo < a.lo_ ? 1U : 0U), lo);
  }
  [[gnu::always_inline]] friend constexpr Int128 operator-(Int128 a, Int128 b) {
    return from_limbs(a.hi_ - b.hi_ - (a.lo_ < b.lo_ ? 1U : 0U), a.lo_ - b.lo_);
  }
  [[gnu::always_inline]] friend constexpr Int128 operator-(Int128 a) { return Int128{} - a; }
  [[gnu::always_inline]] friend constexpr Int128 operator*(Int128 a, Int128 b) {
    // Modulo 2^128 the two's complement product is the unsigned one: lo*lo in full plus the
    // cross terms' low halves in the high word (hi*hi only reaches bit 128 and above).
    const detail::Limbs p = detail::mul_64x64(a.lo_, b.lo_);
    return from_limbs(p.hi + a.hi_ * b.lo_ + a.lo_ * b.hi_, p.lo);
  }
  [[gnu::always_inline]] friend constexpr Int128 operator/(Int128 a, Int128 b) {
    const detail::DivMod qr = detail::udivmod(a.magnitude(), b.magnitude());
    const Int128 q = from_limbs(qr.quotient.hi, qr.quotient.lo);
    return a.is_negative() != b.is_negative() ? -q : q;
  }
  [[gnu::always_inline]] friend constexpr Int128 operator%(Int128 a, Int128 b) {
    const detail::DivMod qr = detail::udivmod(a.magnitude(), b.magnitude());
    const Int128 r = from_limbs(qr.remainder.hi, qr.remainder.lo);
    return a.is_negative() ? -r : r;
  }
  [[gnu::always_inline]] friend constexpr Int128 operator<<(Int128 a, int n) {
    const detail::Limbs s = detail::shl(detail::Limbs{a.hi_, a.lo_}, n);
    return from_limbs(s.hi, s.lo);
  }
  [[gnu::always_inline]] friend constexpr Int128 operator>>(Int128 a, int n) {  // arithmetic
    const detail::Limbs s = detail::shr(detail::Limbs{a.hi_, a.lo_}, n);
    if (!a.is_negative() || n == 0) return from_limbs(s.hi, s.lo);
    const detail::Limbs fill =
        detail::shl(detail::Limbs{~std::uint64_t{0}, ~std::uint64_t{0}}, 128 - n);
    return from_limbs(s.hi | fill.hi, s.lo | fill.lo);
  }

  [[gnu::always_inline]] constexpr Int128& operator+=(Int128 b) { return *this = *this + b; }
  [[gnu::always_inline]] constexpr Int128& operator-=(Int128 b) { return *this = *this - b; }
  [[gnu::always_inline]] constexpr Int128& operator*=(Int128 b) { return *this = *this * b; }
  [[gnu::always_inline]] constexpr Int128& operator/=(Int128 b) { return *this = *this / b; }
  [[gnu::always_inline]] constexpr Int128& operator%=(Int128 b) { return *this = *this % b; }
  [[gnu::always_inline]] constexpr Int128& operator<<=(int n) { return *this = *this << n; }
  [[gnu::always_inline]] constexpr Int128& operator>>=(int n) { return *this = *this >> n; }
  [[gnu::always_inline]] constexpr Int128& operator++() { return *this += 1; }
  [[gnu::always_inline]] constexpr Int128& operator--() { return *this -= 1; }

  [[gnu::always_inline]] friend constexpr bool operator==(const Int128& a,
                                                          const Int128& b) = default;
  [[gnu::always_inline]] friend constexpr std::strong_ordering operator<=>(Int128 a, Int128 b) {
    // Signed order of the high words, then unsigned order of the low words.
    const auto ah = static_cast<std::int64_t>(a.hi_);
    const auto bh = static_cast<std::int64_t>(b.hi_);
    if (ah != bh) return ah <=> bh;
    return a.lo_ <=> b.lo_;
  }

  // Decimal text, for test failure messages.
  std::string to_string() const {
    detail::Limbs m = magnitude();
    if (m.hi == 0 && m.lo == 0) return "0";
    std::string digits;
    constexpr detail::Limbs kTen{0, 10};
    while (m.hi != 0 || m.lo != 0) {
      const detail::DivMod qr = detail::udivmod(m, kTen);
      digits.insert(digits.begin(), static_cast<char>('0' + qr.remainder.lo));
      m = qr.quotient;
    }
    return is_negative() ? "-" + digits : digits;
  }
  friend std::ostream& operator<<(std::ostream& os, Int128 v) { return os << v.to_string(); }

 private:
  // |v| as an unsigned 128-bit value (|min()| = 2^127 is representable unsigned).
  [[gnu::always_inline]] constexpr detail::Limbs magnitude() const {
    if (!is_negative()) return detail::Limbs{hi_, lo_};
    const Int128 n = -*this;
    return detail::Limbs{n.hi_, n.lo_};
  }

  std::uint64_t hi_ = 0;
  std::uint64_t lo_ = 0;
};

}  // namespace ebike::fixed::test
