// Must not compile: equality between two different Q formats.
// EXPECTED-ERROR: no match for .*operator==|invalid operands to binary expression
// The control build (-DEBIKE_COMPILE_FAIL_CONTROL) replaces the bad line by a valid one and
// must compile cleanly, so the failure above can only come from that line.
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {
bool same(Q8_23 a, Q1_30 b) {
#ifdef EBIKE_COMPILE_FAIL_CONTROL
  return a == q_cast<Q8_23>(b);
#else
  return a == b;
#endif
}
}  // namespace ebike::fixed
