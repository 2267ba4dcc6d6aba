// Division of Q-format numbers with a named result format.
//
// Conventions (see q.hpp for the Q type itself)
// - div<Out>(a, b): the exact quotient a / b rounded once to Out, to nearest, ties away from
//   zero (sign-symmetric: div(-a, b) == div(a, -b) == -div(a, b)), then saturated to the
//   symmetric range of Out. Nothing wraps.
// - Division by zero does not trap and returns no sentinel: x / 0 saturates to Out::max() or
//   Out::min() with the sign of x, and 0 / 0 == 0. Callers that must distinguish "infinite"
//   from "large" check the divisor themselves.
// - reciprocal<Out>(x) == 1 / x rounded and saturated the same way; reciprocal(0) == Out::max().
// - Only 64-bit integer arithmetic (long division in at most two steps, no __int128), so the
//   same code runs on 32-bit Cortex-M0+ (where 64-bit division is a libgcc call).
// - Accuracy (tests/fixed/divide_test.cpp, exhaustive edge sets + random sweeps over several
//   format triples against long double): max error 0.5 LSB of Out, i.e. correctly rounded.
#pragma once

#include <cstdint>

#include "ebike/fixed/q.hpp"

namespace ebike::fixed {

template <QFormat Out, int IA, int FA, int IB, int FB>
constexpr Out div(Q<IA, FA> a, Q<IB, FB> b) noexcept {
  // a / b = (A / B) * 2^(FB - FA); in Out units that is (A / B) * 2^(FB - FA + F_out).
  return Out::from_raw(detail::divide_raw(a.raw(), b.raw(), FB - FA + Out::frac_bits));
}

template <QFormat Out, int I, int F>
constexpr Out reciprocal(Q<I, F> x) noexcept {
  // 1 / x = 2^F / X; in Out units 2^(F + F_out) / X. 1 itself need not be representable in
  // x's format (Q0_31), so the numerator is the integer 1 with the whole scale in the shift.
  if (x.raw() == 0) return Out::max();
  const bool negative = x.raw() < 0;
  const std::uint64_t q =
      detail::divide_magnitude(1, F + Out::frac_bits, detail::unsigned_magnitude(x.raw()));
  const auto r = static_cast<std::int64_t>(q);
  return Out::from_raw(negative ? -r : r);
}

}  // namespace ebike::fixed
