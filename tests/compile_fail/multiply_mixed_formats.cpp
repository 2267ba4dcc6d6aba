// Must not compile: the same-format operator* applied to two formats.
// EXPECTED-ERROR: no match for .*operator\*|invalid operands to binary expression
// The control build (-DEBIKE_COMPILE_FAIL_CONTROL) replaces the bad line by a valid one and
// must compile cleanly, so the failure above can only come from that line.
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {
Q8_23 product(Q8_23 a, Q1_30 b) {
#ifdef EBIKE_COMPILE_FAIL_CONTROL
  return mul<Q8_23>(a, b);
#else
  return a * b;
#endif
}
}  // namespace ebike::fixed
