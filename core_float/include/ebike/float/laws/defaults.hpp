// Default assist parameters of the float core; the fixed core's default_assist_params() and
// fixed::host::to_fixed(default_assist_params()) give the same values in Q formats.
//
// Conventions: SI units, see ebike/law/params.hpp. Sources of each number are cited inline.
#pragma once

#include "ebike/float/numerics.hpp"
#include "ebike/law/params.hpp"

namespace ebike::flt {

using AssistParams = law::AssistParams<Numerics>;

constexpr AssistParams default_assist_params() noexcept {
  AssistParams p{};
  p.rated_torque_nm = 45.0;  // Ho et al. Table 5: maximum torque 45 N·m
  p.rated_power_w = 250.0;   // Ho et al. Table 5: rated power 250 W (EU pedelec class)
  p.ct_torque_nm = 45.0;     // Ho et al. sec. 4.2 / 5.1: CT holds the 45 N·m rated torque
  // Below this the SPPT/DPPT/CGPT gain rated/peak would explode on a light pedal stroke: with
  // 15 N·m the gain is at most 3 (Ho's own ride: peak 48.78 N·m, gain 0.92).
  p.pedal_peak_floor_nm = 15.0;
  p.cgpt_ref_torque_nm = 25.0;  // Ho et al. sec. 5.3: T_ref = 25 N·m
  // A crank still for 0.5 s is a stop (Deruyter's 500 ms crank stop, seed notes 002).
  p.standstill_timeout_s = 0.5;
  p.proportional_ratio = 1.0;  // Fan ch. 1: commercial EPBs assist 1:1
  // Ho et al. sec. 4.1: 30 N·m mean pedal torque gives 24.60 N·m at the wheel (0.82), which is
  // also what makes sec. 4.2's "T_M = 1.83 T_pdl" hold (45 / 24.6). K_gear = 44/14 of eq (3)
  // is not reproducible (seed notes), so the self-consistent 0.82 is used.
  p.drivetrain_ratio = 0.82;
  p.wheel_radius_m = 0.35;          // Ho et al. Table 2
  p.power_min_speed_mps = 1.0;      // power assist: ω_wheel ≥ 1 m/s / R_w (no P/0 at start)
  p.cadence_threshold_rad_s = 1.0;  // ≈ 10 rpm, like the PAS start threshold of bbs-fw
  p.backpedal_cadence_rad_s = 0.5;  // ≈ 5 rpm backwards: below sensor noise, above jitter
  p.power_factor = {0.0, 0.5, 1.0, 1.5, 2.0, 3.0};             // OSF-style power assist levels
  p.torque_factor = {0.0, 0.5, 1.0, 1.5, 2.0, 3.0};            // OSF-style torque assist levels
  p.cadence_torque_fraction = {0.0, 0.2, 0.4, 0.6, 0.8, 1.0};  // bbs-fw level percentages
  // eMTB: gain = s × T_pdl; level 3 gives gain 1 at 20 N·m and 2 at 40 N·m.
  p.emtb_sensitivity_per_nm = {0.0, 0.02, 0.035, 0.05, 0.07, 0.1};
  p.emtb_max_gain = 4.0;
  p.walk_torque_nm = 10.0;      // enough to push a 25 kg bike up a ramp; limiter caps 6 km/h
  p.handover_rate_per_s = 5.0;  // a hand-over blends the seed command out in 0.2 s
  return p;
}

}  // namespace ebike::flt
