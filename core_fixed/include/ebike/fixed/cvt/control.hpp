// Fixed-point twin of the CVT cadence / support control law (ebike/cvt/control.hpp, seed 002
// sec. 3.3): the same steps in the same order, in Q formats. Parameters arrive precomputed
// (host-side, ebike/fixed/host/cvt_control_convert.hpp), so the control path multiplies, adds,
// compares and shifts, with two integer divisions for the MG1 power limit (P / w); no floating
// point (cross-built with -mgeneral-regs-only).
//
// Conventions
// - Signs and units as in ebike/cvt/control.hpp; signals in the formats of
//   ebike/fixed/cvt/signals.hpp (speeds Q8_23, MG1 speed Q12_19, torques Q8_23).
// - Internal formats (why: docs/cvt-control.md, "Fixed point"):
//   - crank target (rate-limiter state) and its per-tick steps CrankState = Q6_25 (+-64 rad/s,
//     LSB 3.0e-8 rad/s): a 2 s ramp is 2000 steps, whose rounding must not add up to a visible
//     drift;
//   - C_v, C_T, fractions Q1_30; gear coefficients > 1 Q5_26, < 1 Q0_31 (K_ms rho / K_rc);
//   - MG2 torque is formed in Q12_19 (the rider's torque at the wheel reaches 3.3 x 250 N·m
//     before the clamp) and clamped to mg2_max before it is cast to Q8_23;
//   - f_s(v) table and f_s^d Q5_26;
//   - stroke-envelope hold: the two half-turn maxima and the stop filter Q8_23 (torques), the
//     filter gain dt / tau Q1_30; the half-turn is the crank angle's top bit;
//   - the crank speed back-calculated from the MG1 target is formed in Q10_21 (its two terms
//     reach 3.3 x 100 and 0.23 x 1000 rad/s before they cancel).
// - Rate: one step per control tick (the per-tick steps are precomputed for the nominal dt).
// - Implausible input: a field outside its plausibility bound, which includes the saturated
//   word that a NaN measurement becomes on the way in (from_measurement), or valid == false:
//   hold the previous MG1 target, MG2 zero (as the float law does for NaN and huge values).
#pragma once

#include <array>
#include <cstddef>

#include "ebike/fixed/cvt/signals.hpp"
#include "ebike/fixed/divide.hpp"
#include "ebike/fixed/q.hpp"

namespace ebike::fixed::cvt {

using Q5_26 = Q<5, 26>;
using Q6_25 = Q<6, 25>;
using Q9_22 = Q<9, 22>;
using Q10_21 = Q<10, 21>;
using CrankState = Q6_25;
using Fraction = Q1_30;

inline constexpr std::size_t kSupportNodes = 32;  // == ebike::cvt::kSupportNodes

// Every constant the step needs, in its Q format (built by host::to_fixed from the float
// ebike::cvt::CadenceControlParams; names follow the float fields and derived members).
struct CadenceControlParams {
  ShaftSpeed omega_opt_rad_s{};
  Q5_26 inv_v_switch{};  // 1 / v_switch, per m/s
  BikeSpeed v_fix_mps{};
  Torque torque_threshold_nm{};
  Q5_26 inv_torque_span{};  // 1 / (T_full - T_threshold), per N·m
  Torque stop_torque_nm{};  // stroke-envelope hold dropped at or below this (filtered)
  Fraction stop_alpha{};    // dt / stop_filter_tau_s
  CrankState rise_step{};   // per tick
  CrankState fall_step{};   // per tick
  BikeSpeed standstill_speed_mps{};
  MotorSpeed mg1_dead_zone_rad_s{};
  Torque hold_torque_max_nm{};
  Q12_19 hold_damping_nm_per_mps{};
  MotorSpeed mg1_target_max_rad_s{};  // 95 % of max speed
  Torque mg1_stall_torque_nm{};
  MotorSpeed mg1_max_speed_rad_s{};  // no-load speed
  Q16_15 mg1_rated_power_w{};
  Q1_30 torque_slope{};      // T_stall / w_max, N·m per rad/s
  Q1_30 inv_stall_torque{};  // 1 / T_stall, per N·m
  Fraction step_through_trip{};
  Fraction inv_target_fraction{};  // 1 / 0.9
  MotorSpeed fallback_step{};      // per tick
  Q5_26 willis_wheel{};            // MG1 = willis_wheel w_wheel - willis_crank w_crank
  Q5_26 willis_crank{};
  Q5_26 crank_wheel{};  // crank = crank_wheel w_wheel - crank_mg1 w_mg1
  Q0_31 crank_mg1{};
  Q5_26 wheel_per_crank_torque{};  // G = (1 + rho) / K_rc
  Q0_31 mg1_per_crank_torque{};    // K_ms rho / K_rc
  Torque mg2_max_torque_nm{};
  bool mg2_fitted = true;
  std::array<Q5_26, kSupportNodes> support_table{};
  Q5_26 inv_support_step{};  // nodes per m/s
  Q5_26 diff_support_s{};
  Fraction filter_alpha{};  // dt / tau
  Q8_23 inv_tau{};          // 1 / tau, per s
  TorqueRate max_torque_rate{};
  Q5_26 regen_factor{};
  Q5_26 inv_regen_fade{};
  // Plausibility bounds.
  BikeSpeed max_bike_speed_mps{};
  ShaftSpeed max_wheel_speed_rad_s{};
  ShaftSpeed max_crank_speed_rad_s{};
  MotorSpeed max_mg1_speed_rad_s{};
  Torque max_torque_nm{};
};

// Mirror of ebike::cvt::ControlStatus.
struct ControlStatus {
  ShaftSpeed crank_request_rad_s{};
  CrankState crank_target_rad_s{};
  Fraction c_v{};
  Fraction c_t{};
  Torque envelope_nm{};  // the held stroke envelope C_T used
  Q5_26 support_factor{};
  TorqueRate torque_rate_nm_s{};
  bool standstill = false;
  bool dead_zone = false;
  bool crank_hold = false;
  bool step_through = false;
  bool step_through_fallback = false;
  bool saturated = false;
  bool backpedal = false;
  bool input_fault = false;
};

class CadenceController {
 public:
  explicit CadenceController(const CadenceControlParams& params) noexcept : p_(params) {}

  Command step(const Estimate& estimate) noexcept;
  void reset() noexcept;
  void reset(const Estimate& estimate) noexcept;

  [[nodiscard]] const ControlStatus& status() const noexcept { return status_; }
  [[nodiscard]] const CadenceControlParams& params() const noexcept { return p_; }
  [[nodiscard]] Q5_26 support_factor(BikeSpeed v) const noexcept;

 private:
  [[nodiscard]] bool plausible(const Estimate& e) const noexcept;

  CadenceControlParams p_;
  CrankState crank_target_{};
  MotorSpeed mg1_target_{};
  Torque torque_filtered_{};
  Torque peak_current_{};    // envelope maximum in the current crank half-turn
  Torque peak_previous_{};   // ... in the previous one
  Torque stop_filtered_{};   // envelope clipped at T_threshold, low-passed
  bool upper_half_ = false;  // crank angle in [pi, 2 pi): the binary angle's top bit
  bool guard_active_ = false;
  ControlStatus status_{};
};

}  // namespace ebike::fixed::cvt
