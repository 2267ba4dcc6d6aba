// Host-side conversions between double and the Q formats, for configuration, tests,
// telemetry and the simulator. Host-only: nothing in core_fixed/src includes this header,
// so no floating point reaches the production objects (codegen_checks verifies that).
//
// Conventions: from_double rounds to nearest (ties away from zero) and saturates; NaN maps
// to zero (the caller that cares about NaN checks for it before converting: the limiter's
// input validation runs on the float side of the boundary).
#pragma once

#include <cmath>
#include <cstdint>

#include "ebike/fixed/angle.hpp"
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {

template <QFormat Out>
Out from_double(double value) noexcept {
  if (std::isnan(value)) return Out::zero();
  const double scaled = std::ldexp(value, Out::frac_bits);
  const double limit = static_cast<double>(detail::kRawMax);
  if (scaled >= limit) return Out::max();
  if (scaled <= -limit) return Out::min();
  return Out::from_raw(static_cast<std::int64_t>(std::round(scaled)));
}

template <QFormat Q>
double to_double(Q x) noexcept {
  return x.to_double();
}

// Radians (any value) to a binary angle, wrapped to one turn, rounded to the nearest count.
inline BinaryAngle angle_from_radians(double radians) noexcept {
  if (!std::isfinite(radians)) return BinaryAngle{};
  constexpr double kTwoPi = 6.283185307179586476925;
  double turns = radians / kTwoPi;
  turns -= std::floor(turns);
  const auto counts = static_cast<std::uint64_t>(std::llround(std::ldexp(turns, 32)));
  return BinaryAngle::from_raw(static_cast<std::uint32_t>(counts & 0xFFFFFFFFULL));
}

inline double to_radians(BinaryAngle a) noexcept { return a.to_radians(); }

}  // namespace ebike::fixed
