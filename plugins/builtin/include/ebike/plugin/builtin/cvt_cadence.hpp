// The built-in CVT strategy "cvt_cadence" (plugin ABI 1.1, drivetrain EBIKE_DRIVETRAIN_CVT):
// Heidbuchel's cadence / support law (seed 002 sec. 3.3; ebike/cvt/control.hpp and its fixed
// twin ebike/fixed/cvt/control.hpp) behind the plugin ABI, with the rider's controls on top.
//
// Conventions
// - Parameters: the user-facing subset of ebike::cvt::CadenceControlParams, doubles in SI
//   units with the unit in the name; defaults are the law's defaults; ranges keep the law valid
//   (no division by zero, a rate limiter that moves) and every derived constant inside its Q
//   format (ebike/fixed/cvt/control.hpp). torque_full_nm >= torque_threshold_nm + 0.1 is checked
//   in create().
// - Rider controls (docs/plugins.md, "ABI 1.1"): MG1 always runs the cadence law; the MG2
//   support is scaled by level / 3 (level 3 = the seed's f_s; levels above 5 read as 5) and
//   capped by mg2_max_torque_nm; level 0 or brake: MG2 = 0. The law itself runs with its MG2
//   clamp at 3 x mg2_max_torque_nm, so that the cap after the scaling is the only one that
//   binds: clamp(k/3 · u, ±m) for every level k >= 1, and at level 3 exactly the law's output.
// - Signs, units, Q formats: those of ebike/cvt/signals.hpp and ebike/fixed/cvt/signals.hpp.
// - Tick period: one step per tick of the input's dt_s. The law's per-tick constants are
//   derived for 1 ms in create() and re-derived on the control thread, without allocation, when
//   an acceptable dt_s (kMinTickS .. kMaxTickS and at most torque_rate_tau_s) differs from the
//   one they were derived for by more than 1/1024; the law then re-engages from the current
//   Estimate (bumpless reset). A non-finite, non-positive or absurd dt_s is refused (reset and
//   step return kUnsupportedTick: a fault, the host's containment takes over). The same rule in both numerics (the fixed one: ebike/plugin/builtin/cvt_cadence_fixed.hpp).
// - This header and cvt_cadence.cpp are the host-side half (doubles in create(), the f64
//   path); the fixed path is cvt_cadence_fixed.cpp, without floating point (docs/codegen.md).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "ebike/cvt/control.hpp"
#include "ebike/plugin/builtin/cvt_cadence_fixed.hpp"

namespace ebike::builtin::cvt_cadence {

using Params = ebike::cvt::CadenceControlParams;

// One exposed parameter: a double field of the law's parameters.
struct ParamSpec {
  const char* name;
  const char* description;
  double min_value;
  double max_value;
  double Params::*field;
};

// Ranges: omega_opt <= 20 rad/s keeps the crank target well inside the plausibility bound
// (50 rad/s) and the Q6_25 limiter state (±64); 1 / v_switch, 1 / (T_full − T_thr) and
// 1 / regen_fade stay below 32 (Q5_26); support_max <= 4 keeps f_s G T_cyc inside Q12_19
// (4 × 3.32 × 250 = 3318 < 4096); mg2_max <= 80 keeps the law's internal clamp 3 × mg2_max
// inside Q8_23 (±256); dt / tau <= 0.2 and 1 / tau <= 200 (Q1_30, Q8_23).
inline constexpr std::array<ParamSpec, 17> kParams{{
    {"omega_opt_rad_s", "optimal cadence omega_opt (seed 002 sec. 3.3.2; 70 rpm)", 1.0, 20.0,
     &Params::omega_opt_rad_s},
    {"v_switch_mps", "C_v = v / v_switch: fixed-gear feel up to this bike speed", 0.5, 10.0,
     &Params::v_switch_mps},
    {"v_fix_mps", "C_T = 1 (pedals follow the bike) at and below this speed", 0.1, 10.0,
     &Params::v_fix_mps},
    {"torque_threshold_nm", "torque envelope at which C_T leaves 0 (T_threshold)", 0.0, 50.0,
     &Params::torque_threshold_nm},
    {"torque_full_nm", "torque envelope at which C_T reaches 1 (>= threshold + 0.1)", 0.5, 100.0,
     &Params::torque_full_nm},
    {"build_up_time_s", "cadence build-up: (dw/dt)max = omega_opt C_v(v_fix) / this", 0.1, 10.0,
     &Params::build_up_time_s},
    {"stop_time_s", "cadence stop: (dw/dt)min = omega_opt / this (seed: 200 ms)", 0.02, 5.0,
     &Params::stop_time_s},
    {"standstill_speed_mps", "below this bike speed: standstill (MG1 dead zone)", 0.05, 1.0,
     &Params::standstill_speed_mps},
    {"hold_torque_max_nm", "crank hold at standstill up to this rider torque (0 = off)", 0.0, 50.0,
     &Params::hold_torque_max_nm},
    {"mg2_max_torque_nm", "cap of the MG2 (front hub) torque command, every level", 0.0, 80.0,
     &Params::mg2_max_torque_nm},
    {"accel_c1_mps2", "desired acceleration a = c1 - c2 v: c1 (Snare, sec. 3.3.4)", 0.0, 10.0,
     &Params::accel_c1_mps2},
    {"accel_c2_per_s", "desired acceleration a = c1 - c2 v: c2", 0.0, 1.0, &Params::accel_c2_per_s},
    {"support_max", "cap of the support factor f_s", 0.0, 4.0, &Params::support_max},
    {"diff_support_s", "f_s^d: MG2 torque per N m/s of rider-torque rate", 0.0, 0.5,
     &Params::diff_support_s},
    {"torque_rate_tau_s", "time constant of the rider-torque rate estimate", 0.005, 1.0,
     &Params::torque_rate_tau_s},
    {"regen_factor", "backward pedalling: MG2 regeneration per rider torque at the wheel", 0.0, 4.0,
     &Params::regen_factor},
    {"regen_fade_speed_mps", "regeneration faded in over 0 .. this bike speed", 0.1, 5.0,
     &Params::regen_fade_speed_mps},
}};

// The law's MG2 clamp is this many times the user's cap (see Conventions).
inline constexpr double kInternalMg2Headroom = 3.0;
// Accepted tick periods (kMinTickQ0_31 / kMaxTickQ0_31 in the fixed half: the same values).
inline constexpr double kMinTickS = 1.0e-4;
inline constexpr double kMaxTickS = 1.0e-2;
static_assert(kMinTickQ0_31 == static_cast<std::int32_t>(kMinTickS * 2147483648.0 + 0.5));
static_assert(kMaxTickQ0_31 == static_cast<std::int32_t>(kMaxTickS * 2147483648.0 + 0.5));

// MG2 scale at an assist level (levels above kMaxLevel read as kMaxLevel).
[[nodiscard]] constexpr double level_scale(std::uint8_t level) noexcept {
  const std::uint8_t k = level > kMaxLevel ? kMaxLevel : level;
  return static_cast<double>(k) / static_cast<double>(kNominalLevel);
}

}  // namespace ebike::builtin::cvt_cadence
