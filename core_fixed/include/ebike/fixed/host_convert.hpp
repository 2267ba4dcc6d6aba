// Host-side conversions between double and the Q formats, for configuration, tests,
// telemetry and the simulator. Host-only: nothing in core_fixed/src includes this header,
// so no floating point reaches the production objects (codegen_checks verifies that).
//
// Conventions: from_double rounds to nearest (ties away from zero) and saturates; NaN maps
// to zero (parameters: configuration validation rejects non-finite values before this).
// from_measurement is the variant for inputs: NaN maps to +max, which the fixed limiter's
// plausibility checks reject, so a NaN sensor faults in both cores.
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

// A measurement (sensor reading, estimator output) crossing into the fixed core: like
// from_double, except that a NaN becomes +max. A Q word cannot say "not a number", and zero
// is a plausible reading, so a NaN speed would read as standstill and lift the speed limit;
// a saturated word is out of every plausibility range, so the fixed limiter faults on it as
// the float limiter faults on the NaN.
template <QFormat Out>
Out from_measurement(double value) noexcept {
  if (std::isnan(value)) return Out::max();
  return from_double<Out>(value);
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
  const auto counts = static_cast<std::uint64_t>(std::llround(turns * 4294967296.0));
  return BinaryAngle::from_raw(static_cast<std::uint32_t>(counts & 0xFFFFFFFFULL));
}

inline double to_radians(BinaryAngle a) noexcept { return a.to_radians(); }

}  // namespace ebike::fixed
