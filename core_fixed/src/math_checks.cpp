// Compile-time checks of the math headers: every production build (including cross builds for
// the microcontroller) evaluates these with the target's integer widths, so a kernel that
// relied on a 64-bit `long` or on __int128 would fail here rather than on the bike.
#include "ebike/fixed/math.hpp"

namespace ebike::fixed {
static_assert(div<Q8_23>(Q8_23{1.0L}, Q8_23{3.0L}).raw() == 2796203);
static_assert(div<Q8_23>(Q8_23{-1.0L}, Q8_23{}) == Q8_23::min());
static_assert(div<Q0_31>(Q<31, 0>::from_int(1), Q0_31::max()) == Q0_31::max());
static_assert(reciprocal<Q8_23>(Q8_23{0.5L}) == Q8_23{2.0L});
static_assert(sin(BinaryAngle::from_raw(1U << 30)) == Q1_30{1.0L});
static_assert(cos(BinaryAngle::from_raw(1U << 31)) == Q1_30{-1.0L});
static_assert(sin(BinaryAngle::from_degrees(30.0L)).raw() - (1 << 29) <= 1);
static_assert(atan2(Q8_23{1.0L}, Q8_23{-1.0L}).raw() == 3U << 29);
static_assert(atan2_radians<Q2_29>(Q8_23{}, Q8_23{-1.0L}) == Q2_29{3.14159265358979323846L});
static_assert(sqrt(Q8_23{2.25L}) == Q8_23{1.5L});
static_assert(sqrt(Q8_23{-2.0L}) == Q8_23{});
}  // namespace ebike::fixed
