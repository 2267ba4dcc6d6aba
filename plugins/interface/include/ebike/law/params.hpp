// Parameters of every assist law, one struct for both cores (templated on the Numerics policy).
//
// Conventions
// - Units are in the names (SI): *_nm N·m, *_w W, *_mps m/s, *_rad_s rad/s, *_m m, *_s s,
//   *_per_s 1/s, *_per_nm 1/(N·m). Ratios are dimensionless.
// - Per-level tables are indexed by the assist level 0..kMaxAssistLevel; entry 0 is ignored by
//   every law (level 0 is always off) and kept at zero so that a table can be read directly.
// - Rates are expressed as rates (handover_rate_per_s, not a time), and per-N·m gains as gains,
//   so that a law never divides by a parameter at run time or at construction.
// - The float defaults are flt::default_assist_params() (ebike/float/laws/defaults.hpp); the
//   fixed twin is fixed::default_assist_params() (compile-time Q literals) or
//   fixed::host::to_fixed(flt::default_assist_params()) on the host. The two are equal.
// - The motor torque is at the motor output (the wheel for a hub motor, as in Ho et al.);
//   drivetrain_ratio converts the rider's crank torque to the same place.
#pragma once

#include <array>
#include <cstddef>
#include <tuple>
#include <type_traits>

#include "ebike/law/interface.hpp"

namespace ebike::law {

template <Numerics N>
using LevelTable = std::array<typename N::Ratio, kAssistLevels>;

template <Numerics N>
struct AssistParams {
  using Torque = typename N::Torque;
  using Power = typename N::Power;
  using Ratio = typename N::Ratio;
  using Speed = typename N::Speed;
  using AngularSpeed = typename N::AngularSpeed;
  using Length = typename N::Length;
  using Duration = typename N::Duration;

  // --- Motor (Ho et al. Table 5: 36 V, 45 N·m maximum, 250 W) ---
  Torque rated_torque_nm{};  // every law clamps its output to [0, rated_torque_nm]
  Power rated_power_w{};     // cap of the power-based modes (power, hybrid)

  // --- Ho et al. sec. 4 ---
  Torque ct_torque_nm{};            // CT, sec. 4.2: the rated torque, constant while pedalling
  Torque pedal_peak_floor_nm{};     // SPPT/DPPT/CGPT: T_pdl_peak never below this (no 0/0)
  Torque cgpt_ref_torque_nm{};      // CGPT eq (17): T_ref, 25 N·m in sec. 5.3
  Duration standstill_timeout_s{};  // DPPT: crank still this long = a new start (quarter turn off)

  // --- Fan ch. 1: commercial proportional assist ---
  Ratio proportional_ratio{};  // motor : rider at the wheel, 1:1 in commercial EPBs

  // --- Drivetrain and wheel ---
  Ratio drivetrain_ratio{};     // wheel torque per crank torque of the rider
  Length wheel_radius_m{};      // Ho et al. Table 2: R_w = 0.35 m
  Speed power_min_speed_mps{};  // power assist: ω_wheel bounded below by this speed / R_w

  // --- Pedalling detection ---
  AngularSpeed cadence_threshold_rad_s{};  // "pedalling forward" above this (CT, cadence PAS)
  AngularSpeed backpedal_cadence_rad_s{};  // cadence below minus this = pedalling backwards

  // --- Standard modes (TSDZ2 OSF / bbs-fw / VESC PAS style), per assist level ---
  LevelTable<N> power_factor{};             // power assist: P_motor = factor × P_rider
  LevelTable<N> torque_factor{};            // torque assist: T_M = factor × T_pdl × drivetrain
  LevelTable<N> cadence_torque_fraction{};  // cadence PAS: T_M = fraction × rated torque
  LevelTable<N> emtb_sensitivity_per_nm{};  // eMTB: gain = sensitivity × T_pdl (progressive)
  Ratio emtb_max_gain{};                    // eMTB: gain bounded above

  // --- Walk assist ---
  Torque walk_torque_nm{};  // fixed torque while the walk button is held (limiter: 6 km/h)

  // --- Chen: LMI velocity controller ---
  // u = k·x on x = (v − v_d, ∫(v_d − v)) (Chen eq 31), plus eq (10) τ_b,e = c_w v² + τ_r,0.
  Ratio chen_gain_speed_nm_s_per_m{};   // k1 [N·m per m/s]
  Ratio chen_gain_integral_nm_per_m{};  // k2 [N·m per m of integrated speed error]
  Ratio chen_wind_nm_s2_per_m2{};       // eq (10) c_w = r·½ρC_wA [N·m per (m/s)²]
  Torque chen_rolling_torque_nm{};      // eq (10) τ_r,0, nominal tyre resistance torque
  Ratio chen_command_rate_per_s{};      // v_d low-pass: the step to the target in 1/rate s
  std::array<Speed, kAssistLevels> chen_target_speed_mps{};  // accelerator → v_d, per level

  // --- Fan ch. 4-5: DOB and repetitive control ---
  // Fan eq (3.15) divided by r_F, a force balance in m/s: M_eq dv/dt + B_v v = N U + d + F_h,
  // with the nominal values of eq (4.12) (docs/observer-laws.md).
  Ratio fan_equiv_mass_kg{};               // M_eq = m_Tn + J_n/r_F² [kg]
  Ratio fan_damping_n_s_m{};               // B_v = B_n/r_F² + K_b K_t/(R r_F²) + D_n [N per m/s]
  Ratio fan_thrust_per_volt_n_v{};         // N_n = K K_t/(R r_F) [N per driver volt]
  Torque fan_motor_nm_per_v{};             // K K_t/R: hub torque per driver volt (the drive's map)
  Ratio fan_input_max_v{};                 // driver input saturation 0..max [V] (Fig. 4.10)
  Ratio fan_rider_thrust_per_nm{};         // F_h per crank torque: chain ratio / r_R [1/m]
  AngularSpeed fan_dob_bandwidth_rad_s{};  // Q(s) = (w/(s + w))², w = 1 rad/s (eq 4.23)
  Duration fan_rc_sample_s{};              // time-domain RC sample period T_s (sec. 5.3: 0.1 s)
  Ratio fan_rc_effort{};                   // share of the repetitive correction applied (Fan: 0.2)
  Ratio fan_rc_assist_ratio{};             // k_assist: DC assist per rider force (1 = 1:1)

  // --- Hand-over (AssistSeed) ---
  Ratio handover_rate_per_s{};  // blend weight rate after reset(): full hand-over in 1/rate s
};

// A compile-time list of law types, in a fixed order shared by the two cores.
template <class... Laws>
struct LawList {
  static constexpr std::size_t size = sizeof...(Laws);
  using tuple = std::tuple<Laws...>;
  template <std::size_t I>
  using at = std::tuple_element_t<I, tuple>;

  // Calls f(std::type_identity<L>{}) for each law L, in order.
  template <class F>
  static constexpr void for_each(F&& f) {
    (f(std::type_identity<Laws>{}), ...);
  }
  static constexpr std::array<std::string_view, sizeof...(Laws)> names{Laws::name...};
};

}  // namespace ebike::law
