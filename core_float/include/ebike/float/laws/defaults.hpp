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
  p.walk_torque_nm = 10.0;  // enough to push a 25 kg bike up a ramp; limiter caps 6 km/h
  // Chen: LMI velocity controller (docs/chen-lmi.md). Chen eq (31) gain, used in SI.
  p.chen_gain_speed_nm_s_per_m = -1.9495;
  p.chen_gain_integral_nm_per_m = 0.1518;
  // Eq (10) in SI with the radius eq (4) keeps: r·½ρC_wA = 0.1524·½·1.293·1.8·0.35.
  p.chen_wind_nm_s2_per_m2 = 0.0620718;
  p.chen_rolling_torque_nm = 1.0080 * 9.8;  // Chen sec. 2.4: τ_r,0 = 1.0080 kgf·m (W = 80)
  p.chen_command_rate_per_s = 1.0;          // v_d: a low-passed step (Chen sec. 4.2), 1 s
  // Chen sec. 4.2: v_d = φ v_max / φ_max, with the level as φ: 5 km/h per level (the seed's
  // scenario is level 1), 25 km/h at level 5.
  p.chen_target_speed_mps = {0.0, 5.0 / 3.6, 10.0 / 3.6, 15.0 / 3.6, 20.0 / 3.6, 25.0 / 3.6};
  // Fan ch. 4-5 (docs/observer-laws.md). Eq (4.12) nominal: m_Tn = 110 kg, J_n = 0.351,
  // B_n = 9.27e-3, D_n = 0.1; Table 3.2: R = 0.4, K = 10, K_t = K_b = 0.258; r_F = 0.35.
  p.fan_equiv_mass_kg = 112.86531;        // 110 + 0.351 / 0.35²
  p.fan_damping_n_s_m = 1.5341224;        // 9.27e-3/0.35² + 0.258²/(0.4·0.35²) + 0.1
  p.fan_thrust_per_volt_n_v = 18.428571;  // 10·0.258/(0.4·0.35): N_n of sec. 4.4
  p.fan_motor_nm_per_v = 6.45;            // 10·0.258/0.4
  p.fan_input_max_v = 5.0;                // sec. 4.5: the drive saturates at 5 V
  p.fan_rider_thrust_per_nm = 1.6666667;  // 0.5 chain ratio / r_R 0.30 (docs/models.md)
  p.fan_dob_bandwidth_rad_s = 1.0;        // eq (4.23): Q(s) = 1/(s+1)²
  // Sec. 5.3 designs for ω_h in π/40..π/5 rad/sample at T_s = 0.1 s, i.e. 7.5-30 rpm; 0.05 s maps
  // Fan's 20-60 rpm pedalling range (sec. 5.5.1) into that design range (docs/observer-laws.md).
  p.fan_rc_sample_s = 0.05;
  p.fan_rc_effort = 1.0;        // full effort (the experiment of sec. 5.6 used 0.2)
  p.fan_rc_assist_ratio = 1.0;  // sec. 5.3: k_assist = 1, 1:1 at DC
  p.handover_rate_per_s = 5.0;  // a hand-over blends the seed command out in 0.2 s
  return p;
}

}  // namespace ebike::flt
