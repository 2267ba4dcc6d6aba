// The cadence / support control law of the power-split CVT e-bike (Heidbuchel, seed 002
// sec. 3.3): from the estimator's Estimate, the MG1 target speed (MG1 is speed-controlled and
// sets the crank speed through the planetary gear) and the MG2 target torque (support in the
// front wheel). Derivations, constants and choices: docs/cvt-control.md.
//
// Conventions
// - Signs as in ebike/cvt/drivetrain.hpp: positive speeds and torques drive the bike forward;
//   the rider's torque is positive when pedalling forward, negative when pedalling backwards.
// - SI units, doubles. Speeds at the named shaft (crank, wheel = carrier, MG1 shaft).
// - Rate: one step per control tick of params.dt_s (1 kHz); the rate limits are per second
//   and turned into per-tick steps in the constructor.
// - The control path (step) allocates nothing, blocks on nothing, throws nothing, and its
//   output is finite and bounded (|MG1| <= mg1_speed_saturation * mg1_max_speed_rad_s,
//   |MG2| <= mg2_max_torque_nm) whatever the Estimate holds: an implausible or non-finite
//   Estimate (or valid == false) holds the previous MG1 target and zeroes MG2.
// - Twin: ebike/fixed/cvt/control.hpp computes the same, step by step, in Q formats.
#pragma once

#include <array>
#include <cstddef>

#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/signals.hpp"

namespace ebike::cvt {

// The support-factor table f_s(v) has this many nodes from 0 to (kSupportNodes - 1) * step.
inline constexpr std::size_t kSupportNodes = 32;

struct CadenceControlParams {
  DrivetrainParams drivetrain{};
  double dt_s = 1.0e-3;  // control period (seed 002 sec. 4: 1 kHz master)

  // --- Cadence setpoint omega_crank = omega_opt * C_v * C_T (seed 002 sec. 3.3.2) ---
  double omega_opt_rad_s = 7.330382858376184;  // 70 rpm, the seed's example cadence
  // C_v(v) = clamp(v / v_switch, -1, 1): fixed-gear feel up to v_switch (the seed's design
  // parameter; figure 16 is not in the text). 2.5 m/s = 9 km/h.
  double v_switch_mps = 2.5;
  // C_T = 1 at and below v_fix (fixed gear at all times, pedals follow the bike back and forth).
  double v_fix_mps = 1.25;
  // C_T(T) linear in the torque envelope (figure 17 is not in the text): 0 at and below
  // torque_threshold_nm (the seed's T_threshold, "torque threshold for non-zero torque"),
  // 1 at and above torque_full_nm.
  double torque_threshold_nm = 2.0;
  double torque_full_nm = 6.0;
  // Stroke envelope (docs/cvt-control.md, "The stroke envelope"): C_T uses the largest envelope
  // of the current and the previous crank half-turn (one stroke of the two-per-turn shapes), so
  // the dips between the peaks of a stroke that the estimator reports instantaneously (constant-
  // torque mode) do not slow the crank. The hold is dropped at once when the envelope, clipped
  // at T_threshold and low-passed with stop_filter_tau_s, falls to stop_torque_nm: the rider
  // stopped (sec. 3.3.2: "the crank should immediately be stopped"). 0.5 N·m sits below the
  // weakest dip of a rider who holds C_T = 1 (Wilberts: 26 % of the mean, 0.9 N·m) and above
  // the EKF's noise on a coasting rider once filtered.
  double stop_torque_nm = 0.5;
  double stop_filter_tau_s = 0.02;

  // --- Rate limiter (seed 002 sec. 3.3.3) ---
  double build_up_time_s = 2.0;  // (dw/dt)max = omega_opt * C_v(v_fix) / 2 s
  double stop_time_s = 0.2;      // (dw/dt)min = omega_opt / 200 ms

  // --- Standstill (seed 002 sec. 3.3.3 and 3.3.1 scenario 1) ---
  double standstill_speed_mps = 0.2;  // below: standstill (or when the estimator says so)
  double mg1_dead_zone_rad_s = 20.943951023931955;  // 200 rpm: |target| below -> exactly 0
  // Crank hold (our addition, docs/cvt-control.md): at standstill with 0 <= T_cyc below this,
  // MG2 cancels the rider's drive on the wheel so the pedals stay still under a resting foot.
  // Off (0) by default: without a crank torque sensor the standstill torque is not observable
  // (seed 002 sec. 5.3; the EKF's reads 9 N m RMS off, MG1's low-speed torque bias) and the
  // hold rolled the bike backwards at 0.3 m/s on that phantom. 25 N m with a torque sensor.
  double hold_torque_max_nm = 0.0;
  double hold_damping_nm_per_mps = 100.0;  // MG2 torque per m/s of residual roll

  // --- MG1 limits (seed 002 sec. 3.3.4; 750 W motor, docs/cvt-control.md) ---
  // The same motor as the plant's (ebike/cvt/plant.hpp Mg1Params): the torque limit declines
  // linearly from the stall torque to zero at the no-load speed (the seed's ideal DC motor)
  // and is capped by the rated power (drivetrain.mg1_rated_power_w):
  //   T_lim(w) = min(T_stall (1 - |w| / w_max), P / |w|).
  double mg1_max_speed_rad_s = 418.87902047863906;  // no-load speed, 4000 rpm
  double mg1_speed_saturation = 0.95;               // target <= 95 % of max speed
  double mg1_stall_torque_nm = 12.0;
  double step_through_trip = 0.95;    // guard engages above 95 % of the limit
  double step_through_target = 0.90;  // and slows MG1 to where the torque is 90 %
  double step_through_fallback_rad_s2 = 418.87902047863906;  // -4000 rpm/s

  // --- MG2 support (seed 002 sec. 3.3.4) ---
  double mg2_max_torque_nm = 40.0;
  double accel_c1_mps2 = 3.0;  // a_desired = c1 - c2 * v (Snare's linear decay model)
  double accel_c2_per_s = 0.1;
  double support_max = 4.0;              // cap on f_s (the formula is unbounded as T_cyc,max -> 0)
  double support_step_mps = 0.5;         // f_s(v) table spacing (kSupportNodes nodes)
  double diff_support_s = 0.0;           // f_s^d [N·m of MG2 per N·m/s]; the prototype used 0
  double torque_rate_tau_s = 0.05;       // time constant of the dT/dt estimate
  double max_torque_rate_nm_s = 4000.0;  // bound on dT/dt (seed 002 sec. 5.2: <= 500 N·m/s)
  // Backward pedalling (Deruyter's backward mode, seed 002 sec. 2.4.3): pedals held, MG2
  // regenerates proportionally to the counter-torque, faded in over the first regen_fade m/s.
  double regen_factor = 1.0;
  double regen_fade_speed_mps = 1.0;

  // --- Plausibility bounds of the Estimate (beyond: fault, hold) ---
  double max_bike_speed_mps = 30.0;
  double max_wheel_speed_rad_s = 100.0;
  double max_crank_speed_rad_s = 50.0;
  double max_mg1_speed_rad_s = 1000.0;
  double max_torque_nm = 250.0;
};

// What the law decided on the last tick (telemetry and tests).
struct ControlStatus {
  double crank_request_rad_s = 0.0;  // omega_opt * C_v * C_T before the rate limiter
  double crank_target_rad_s = 0.0;   // after the rate limiter (and the MG1 back-calculation)
  double c_v = 0.0;
  double c_t = 0.0;
  double envelope_nm = 0.0;       // the held stroke envelope C_T used
  double support_factor = 0.0;    // f_s(v) used this tick
  double torque_rate_nm_s = 0.0;  // dT/dt estimate
  bool standstill = false;
  bool dead_zone = false;              // the standstill dead zone zeroed the MG1 target
  bool crank_hold = false;             // MG2 holds the bike at standstill
  bool step_through = false;           // step-through guard limiting |MG1|
  bool step_through_fallback = false;  // ... beyond the stall torque: -4000 rpm/s ramp
  bool saturated = false;              // MG1 target at the 95 % speed bound
  bool backpedal = false;              // negative rider torque: regeneration path
  bool input_fault = false;            // Estimate invalid or implausible: hold
};

namespace detail {
// The host-side design formulas the law is built from (also used by the tests and the fixed
// twin's converter, so that both cores interpolate the same table).
double desired_acceleration_mps2(const CadenceControlParams& p, double v_mps) noexcept;
double mg1_torque_limit_nm(const CadenceControlParams& p, double mg1_rad_s) noexcept;
double velocity_scaling(const CadenceControlParams& p, double v_mps) noexcept;
// Steady-state MG1 speed at bike speed v with the crank at omega_opt * C_v(v) (C_T = 1),
// saturated like the command.
double steady_mg1_speed_rad_s(const CadenceControlParams& p, double v_mps) noexcept;
// f_s(v) of seed 002 sec. 3.3.4, Willis-consistent torque ratio, clamped to [0, support_max].
double support_factor_formula(const CadenceControlParams& p, double v_mps) noexcept;
std::array<double, kSupportNodes> support_table(const CadenceControlParams& p) noexcept;
// The stop filter's per-tick gain dt / tau, clamped to (0, 1]: a tau at or below dt (or zero,
// negative, non-finite) would make the first-order filter overshoot or diverge; 1 = no filter.
double stop_filter_alpha(const CadenceControlParams& p) noexcept;
}  // namespace detail

class CadenceController {
 public:
  explicit CadenceController(const CadenceControlParams& params = {}) noexcept;

  Command step(const Estimate& estimate) noexcept;
  // Back to rest (crank target 0, MG1 target 0, guard off, dT/dt filter at 0).
  void reset() noexcept;
  // Bumpless engagement: seed the crank target and the held MG1 target from an Estimate
  // (falls back to reset() when the Estimate is implausible).
  void reset(const Estimate& estimate) noexcept;

  [[nodiscard]] const ControlStatus& status() const noexcept { return status_; }
  [[nodiscard]] const CadenceControlParams& params() const noexcept { return p_; }
  [[nodiscard]] const std::array<double, kSupportNodes>& support_table() const noexcept {
    return support_table_;
  }
  // f_s(v) by linear interpolation in the table (what step uses).
  [[nodiscard]] double support_factor(double v_mps) const noexcept;

 private:
  [[nodiscard]] bool plausible(const Estimate& e) const noexcept;

  CadenceControlParams p_;
  std::array<double, kSupportNodes> support_table_{};
  // Precomputed from p_ (see the constructor).
  double willis_wheel_ = 0.0;  // MG1 = willis_wheel_ * w_wheel - willis_crank_ * w_crank
  double willis_crank_ = 0.0;
  double crank_wheel_ = 0.0;  // crank = crank_wheel_ * w_wheel - crank_mg1_ * w_mg1
  double crank_mg1_ = 0.0;
  double wheel_per_crank_torque_ = 0.0;  // G = (1 + rho) / K_rc
  double mg1_per_crank_torque_ = 0.0;    // K_ms * rho / K_rc
  double rise_step_rad_s_ = 0.0;
  double fall_step_rad_s_ = 0.0;
  double fallback_step_rad_s_ = 0.0;
  double mg1_target_max_rad_s_ = 0.0;
  double torque_slope_ = 0.0;  // N·m per rad/s of the MG1 torque limit (T_stall / w_max)
  double filter_alpha_ = 0.0;
  double inv_v_switch_ = 0.0;
  double inv_torque_span_ = 0.0;
  double inv_target_fraction_ = 0.0;
  double inv_stall_torque_ = 0.0;
  double inv_tau_ = 0.0;
  double inv_regen_fade_ = 0.0;
  double inv_support_step_ = 0.0;
  double stop_alpha_ = 0.0;  // dt / stop_filter_tau_s

  // State.
  double crank_target_rad_s_ = 0.0;
  double mg1_target_rad_s_ = 0.0;  // last command
  double torque_filtered_nm_ = 0.0;
  double peak_current_nm_ = 0.0;   // envelope maximum in the current crank half-turn
  double peak_previous_nm_ = 0.0;  // ... in the previous one
  double stop_filtered_nm_ = 0.0;  // clipped envelope, low-passed (stop detection)
  bool upper_half_ = false;        // crank angle in [pi, 2 pi)
  bool guard_active_ = false;
  ControlStatus status_{};
};

}  // namespace ebike::cvt
