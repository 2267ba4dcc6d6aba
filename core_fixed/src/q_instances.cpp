// Compile-time checks of the Q-format type; keeps the library non-empty before the laws land.
#include "ebike/fixed/angle.hpp"
#include "ebike/fixed/numerics.hpp"
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {
static_assert(Q8_23{1.5L}.raw() == 3 << 22);
static_assert((-Q8_23{1.5L}).raw() == -(3 << 22));
static_assert(mul<Q8_23>(Q8_23{2.0L}, Q1_30{0.25L}) == Q8_23{0.5L});
static_assert(Q8_23::max() + Q8_23::max() == Q8_23::max());
static_assert(-Q8_23::max() - Q8_23::max() == Q8_23::min());
}  // namespace ebike::fixed
