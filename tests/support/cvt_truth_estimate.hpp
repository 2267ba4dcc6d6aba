// A perfect estimator for the CVT tests: the simulator's truth (ebike/cvt/simulator.hpp) as the
// Estimate a converged EKF would hand the law (ebike/cvt/signals.hpp). Used by the closed-loop
// and safe-mode tests (tests/cvt/) and the recorded rides (cvt_recorded_ride.hpp).
//
// Conventions: SI units and signs of signals.hpp; the mode is kStandstill when bike and crank
// are both within 0.05 of rest (m/s, rad/s), otherwise kSine (the law's support shape).
#pragma once

#include <cmath>

#include "ebike/cvt/signals.hpp"
#include "ebike/cvt/simulator.hpp"

namespace ebike::cvt::test_support {

inline Estimate estimate_from(const Truth& t) {
  Estimate e{};
  e.cyclist_torque_nm = t.cyclist_torque_nm;
  e.cyclist_offset_nm = t.cyclist_equivalent.offset_nm;
  e.cyclist_max_nm = t.cyclist_equivalent.max_nm;
  e.cyclist_phase_rad = t.cyclist_equivalent.phase_rad;
  e.crank_angle_rad = t.crank_angle_rad;
  e.crank_speed_rad_s = t.crank_speed_rad_s;
  e.wheel_speed_rad_s = t.wheel_speed_rad_s;
  e.bike_speed_mps = t.bike_speed_mps;
  e.mg1_speed_rad_s = t.mg1_speed_rad_s;
  e.gradient_rad = t.gradient_rad;
  e.mode = std::fabs(t.bike_speed_mps) < 0.05 && std::fabs(t.crank_speed_rad_s) < 0.05
               ? EstimatorMode::kStandstill
               : EstimatorMode::kSine;
  e.valid = true;
  return e;
}

}  // namespace ebike::cvt::test_support
