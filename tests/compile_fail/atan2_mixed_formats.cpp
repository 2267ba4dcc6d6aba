// Must not compile: atan2 of two different Q formats.
// EXPECTED-ERROR: no matching function for call to .*atan2|no matching function for call to 'atan2'
// The control build (-DEBIKE_COMPILE_FAIL_CONTROL) replaces the bad line by a valid one and
// must compile cleanly, so the failure above can only come from that line.
#include "ebike/fixed/math.hpp"

namespace ebike::fixed {
BinaryAngle direction(Q8_23 y, Q1_30 x) {
#ifdef EBIKE_COMPILE_FAIL_CONTROL
  return atan2(y, q_cast<Q8_23>(x));
#else
  return atan2(y, x);
#endif
}
}  // namespace ebike::fixed
