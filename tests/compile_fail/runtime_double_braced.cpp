// Must not compile: construction of a Q from a runtime double (literals are consteval).
// EXPECTED-ERROR: not usable in a constant expression|is not a constant expression
// The control build (-DEBIKE_COMPILE_FAIL_CONTROL) replaces the bad line by a valid one and
// must compile cleanly, so the failure above can only come from that line.
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {
Q8_23 make(double d) {
  (void)d;
#ifdef EBIKE_COMPILE_FAIL_CONTROL
  Q8_23 q{1.5L};
#else
  Q8_23 q{d};
#endif
  return q;
}
}  // namespace ebike::fixed
