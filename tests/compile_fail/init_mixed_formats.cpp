// Must not compile: initialising one Q format from another.
// EXPECTED-ERROR: conversion from .*Q<1, ?30>.* to non-scalar type .*Q<8, ?23>|no viable conversion
// The control build (-DEBIKE_COMPILE_FAIL_CONTROL) replaces the bad line by a valid one and
// must compile cleanly, so the failure above can only come from that line.
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {
Q8_23 init(Q1_30 b) {
#ifdef EBIKE_COMPILE_FAIL_CONTROL
  Q8_23 a = q_cast<Q8_23>(b);
#else
  Q8_23 a = b;
#endif
  return a;
}
}  // namespace ebike::fixed
