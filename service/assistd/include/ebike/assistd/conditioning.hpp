// The input-conditioning stage of the tick: backend.read → conditioning → (estimator) →
// strategy → limiter → backend.write. Issue 4 fills it (sensor filtering, plausibility
// smoothing, torque-sensor offset tracking); until then it passes the frame through unchanged.
//
// Conventions
// - Control thread, once per tick: no allocation, lock, I/O or logging; never throws.
// - Units as BackendFrame (SI). It may change any field, including valid (a frame it judges
//   unusable is zero torque, like a stale backend frame).
#pragma once

#include "ebike/assistd/backend.hpp"

namespace ebike::assistd {

class InputConditioner {
 public:
  // The seam is a concrete class, not a virtual: issue 4 replaces the body, the loop keeps
  // calling it the same way. dt_s is the nominal tick.
  void operator()(BackendFrame& frame, double dt_s) noexcept {
    static_cast<void>(frame);
    static_cast<void>(dt_s);
  }
};

}  // namespace ebike::assistd
