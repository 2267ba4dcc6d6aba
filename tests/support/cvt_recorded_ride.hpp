// Recorded CVT rides for the cadence / support law tests (tests/cvt/control_fixed_test.cpp,
// tests/plugins/cvt_cadence_test.cpp): the CVT simulator (ebike/cvt/simulator.hpp) ridden
// closed loop by the float law (ebike/cvt/control.hpp) with perfect estimates, every tick's
// Estimate kept as the stream the laws under test are stepped with.
//
// Conventions
// - SI units and signs of ebike/cvt/signals.hpp; the simulator's own tick (1 kHz presets).
// - The Estimate is the simulator's truth as cvt_truth_estimate.hpp's estimate_from() makes it
//   (the same perfect estimator as the closed-loop tests').
// - Header-only; host tests only (allocates the stream).
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include "cvt_truth_estimate.hpp"
#include "ebike/cvt/control.hpp"
#include "ebike/cvt/signals.hpp"
#include "ebike/cvt/simulator.hpp"

namespace ebike::cvt::test_support {

// Rides `scenario` for its whole duration_s with a float law of `params` and appends every
// tick's Estimate to `stream`. `edit(e, index)` may change the Estimate first (index: its
// position in `stream`, counted over every ride appended to it); the law is stepped with, and
// the stream records, the edited one.
template <class Edit>
void record_ride(const Scenario& scenario, const CadenceControlParams& params,
                 std::vector<Estimate>& stream, Edit edit) {
  Simulator sim(scenario);
  CadenceController law(params);
  Truth t = sim.truth();
  const auto ticks = static_cast<std::size_t>(std::llround(scenario.duration_s / scenario.dt_s));
  for (std::size_t i = 0; i < ticks; ++i) {
    Estimate e = estimate_from(t);
    edit(e, stream.size());
    stream.push_back(e);
    t = sim.step(law.step(e)).truth;
  }
}

inline void record_ride(const Scenario& scenario, const CadenceControlParams& params,
                        std::vector<Estimate>& stream) {
  record_ride(scenario, params, stream, [](Estimate&, std::size_t) {});
}

}  // namespace ebike::cvt::test_support
