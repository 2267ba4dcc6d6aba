// Angle wrapping for the float core: the one wrap of a crank, rotor or Hall angle to one turn,
// shared by the rider model (ebike/sim), the CVT sensors and the CVT control law (ebike/cvt).
// A core math header with no dependency beyond <cmath>, so that the CVT code needs nothing of
// the hub-motor simulator.
//
// Conventions
// - Radians, doubles. One turn = [0, 2π) with 2π the double nearest to it (kTwoPiRad).
// - wrap_angle_rad is exact where fmod is (the result is angle - n·kTwoPiRad for an integer n,
//   with no rounding, C++ [c.math.fmod]); the two corrections below each add one rounding.
// - Non-finite input gives NaN (fmod of ±inf, NaN propagates): callers that must stay finite
//   test std::isfinite first.
// - Platform-free, no allocation, no exceptions; usable on the control path.
#pragma once

#include <cmath>

namespace ebike::math {

inline constexpr double kTwoPiRad = 6.283185307179586476925;

// To [0, 2π).
[[nodiscard]] inline double wrap_angle_rad(double angle_rad) noexcept {
  double a = std::fmod(angle_rad, kTwoPiRad);  // in (-2π, 2π), the sign of angle_rad
  if (a < 0.0) a += kTwoPiRad;
  // A tiny negative a rounds up to exactly 2π when added: that is the turn's start.
  if (a >= kTwoPiRad) a = 0.0;
  return a;
}

}  // namespace ebike::math
