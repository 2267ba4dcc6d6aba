// Must not compile: a Q literal outside the range of its format.
// EXPECTED-ERROR: q_literal_out_of_range|not a constant expression
// The control build (-DEBIKE_COMPILE_FAIL_CONTROL) replaces the bad line by a valid one and
// must compile cleanly, so the failure above can only come from that line.
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {

#ifdef EBIKE_COMPILE_FAIL_CONTROL
constexpr Q8_23 kTooBig{255.5L};
#else
constexpr Q8_23 kTooBig{256.0L};  // max is 256 - 2^-23
#endif
static_assert(kTooBig.raw() != 0);
}  // namespace ebike::fixed
