// Recorded CVT rides for the cadence / support law tests (tests/cvt/control_fixed_test.cpp,
// tests/plugins/cvt_cadence_test.cpp): the CVT simulator (ebike/cvt/simulator.hpp) ridden
// closed loop by the float law (ebike/cvt/control.hpp) with perfect estimates, every tick's
// Estimate kept as the stream the laws under test are stepped with.
//
// Conventions
// - SI units and signs of ebike/cvt/signals.hpp; the simulator's own tick (1 kHz presets).
// - The Estimate carries the simulator's truth for what the law reads: rider torque (value,
//   offset, amplitude), crank angle and speed, wheel, bike and MG1 speed; the mode is
//   kStandstill below 0.05 m/s of bike speed, otherwise kSine; valid. Phase and gradient stay
//   0 (the law does not read them). (tests/cvt/truth_estimate.hpp is the closed-loop tests'
//   fuller estimate, with phase, gradient and a standstill that also needs the crank at rest.)
// - Header-only; host tests only (allocates the stream).
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include "ebike/cvt/control.hpp"
#include "ebike/cvt/signals.hpp"
#include "ebike/cvt/simulator.hpp"

namespace ebike::cvt::test_support {

// The perfect Estimate of the recorded rides (see Conventions).
inline Estimate recorded_estimate(const Truth& t) {
  Estimate e{};
  e.valid = true;
  e.mode = std::fabs(t.bike_speed_mps) < 0.05 ? EstimatorMode::kStandstill : EstimatorMode::kSine;
  e.cyclist_torque_nm = t.cyclist_torque_nm;
  e.cyclist_offset_nm = t.cyclist_equivalent.offset_nm;
  e.cyclist_max_nm = t.cyclist_equivalent.max_nm;
  e.crank_angle_rad = t.crank_angle_rad;
  e.crank_speed_rad_s = t.crank_speed_rad_s;
  e.wheel_speed_rad_s = t.wheel_speed_rad_s;
  e.bike_speed_mps = t.bike_speed_mps;
  e.mg1_speed_rad_s = t.mg1_speed_rad_s;
  return e;
}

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
    Estimate e = recorded_estimate(t);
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
