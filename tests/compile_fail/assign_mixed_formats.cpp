// Must not compile: assigning one Q format to another.
// EXPECTED-ERROR: no match for .*operator=|no viable overloaded .*=
// The control build (-DEBIKE_COMPILE_FAIL_CONTROL) replaces the bad line by a valid one and
// must compile cleanly, so the failure above can only come from that line.
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {
Q8_23 assign(Q8_23 a, Q1_30 b) {
#ifdef EBIKE_COMPILE_FAIL_CONTROL
  a = q_cast<Q8_23>(b);
#else
  a = b;
#endif
  return a;
}
}  // namespace ebike::fixed
