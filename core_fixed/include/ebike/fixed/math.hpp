// Umbrella header of the fixed-point math library. Each concept has its own header with its
// conventions and measured accuracy at the top:
// - divide.hpp: div<Out>(a, b), reciprocal<Out>(x)           (correctly rounded, <= 0.5 LSB)
// - trig.hpp:   sin, cos, sincos of a BinaryAngle -> Q1_30
// - atan2.hpp:  atan2(y, x) -> BinaryAngle, atan2_radians<Out>(y, x)
// - sqrt.hpp:   sqrt(x), sqrt<Out>(x)                        (correctly rounded, <= 0.5 LSB)
// Everything is constexpr and noexcept, uses integer arithmetic only (at most 64-bit, no
// __int128) and has no mutable state. See docs/fixed-point.md.
#pragma once

#include "ebike/fixed/atan2.hpp"
#include "ebike/fixed/divide.hpp"
#include "ebike/fixed/sqrt.hpp"
#include "ebike/fixed/trig.hpp"
