// Hub-motor models: the torque the motor actually puts on its wheel for a torque command.
//
// Conventions
// - Signs: positive torque drives the bike forward. Commands outside [min_torque_nm,
//   max_torque_nm] are clamped by the drive (the drives of the seeds cannot regenerate, so
//   min_torque_nm is 0 in every preset).
// - Units: SI; wheel_speed_rad_s is the hub-motor wheel's angular speed (the motor is the hub).
// - Rate: step() once per tick of dt_s (fixed, given at construction). step() never allocates.
// - Kinds:
//   FirstOrderLag    Ho et al. eqs (11)-(13): FOC current loop with pole/zero cancellation
//                    reduces to T_M/T_M* = W_b/(s + W_b); discretised exactly (zero-order hold).
//   FanVoltageDrive  Fan eqs (3.7)-(3.15): the command is turned into the driver input voltage
//                    U (saturated to 0-5 V), current i = (K·U − K_b·ω)/R, torque K_t·i. The
//                    drive cannot sink current (i ≥ 0) and its supply voltage bounds the speed
//                    at which it can still push (see docs/models.md: the ~23 rad/s of Fig. 2.14).
// - Battery power = mechanical power / efficiency when motoring (efficiency × when braking).
#pragma once

#include <algorithm>
#include <cmath>

namespace ebike::sim {

enum class MotorKind { FirstOrderLag, FanVoltageDrive };

struct MotorParams {
  MotorKind kind = MotorKind::FirstOrderLag;
  double max_torque_nm = 45.0;        // Ho Table 5 maximum torque
  double min_torque_nm = 0.0;         // no regeneration
  double bandwidth_rad_s = 125.0;     // W_b of Ho eq (13); not printed in the paper (our choice)
  double max_power_w = 0.0;           // mechanical power limit, 0 = none
  double efficiency = 250.0 / 290.0;  // battery → shaft; Chen: 290 W in, 250 W out
  // FanVoltageDrive only (Fan Table 3.2).
  double resistance_ohm = 0.4;
  double amplifier_gain = 10.0;            // K of eq (3.13)
  double torque_constant_nm_a = 0.258;     // K_t
  double back_emf_v_s_rad = 0.258;         // K_b (= K_t, as Fan assumes)
  double rotor_inertia_kg_m2 = 0.0;        // J; added to the bike's equivalent mass
  double viscous_friction_nm_s_rad = 0.0;  // B; a loss on the wheel
  double input_min_v = 0.0;
  double input_max_v = 5.0;
  // Supply limit of the drive: no torque at or above bus_voltage_v / hub_back_emf_v_s_rad.
  double bus_voltage_v = 36.0;
  double hub_back_emf_v_s_rad = 36.0 / 23.0;
};

// Fan's N = K·K_t/(R·r_F) (thrust per driver volt at standstill), eq (3.15).
[[nodiscard]] double fan_thrust_per_volt_n_v(const MotorParams& p, double wheel_radius_m) noexcept;

class Motor {
 public:
  Motor(const MotorParams& params, double dt_s) noexcept;

  // Advance one tick towards the command at the given wheel speed.
  void step(double torque_command_nm, double wheel_speed_rad_s) noexcept;

  [[nodiscard]] double torque_nm() const noexcept { return torque_nm_; }      // on the wheel
  [[nodiscard]] double input_voltage_v() const noexcept { return input_v_; }  // Fan drive only
  [[nodiscard]] double current_a() const noexcept { return current_a_; }      // Fan drive only
  [[nodiscard]] double mechanical_power_w() const noexcept { return power_w_; }
  [[nodiscard]] double battery_power_w() const noexcept {
    return power_w_ >= 0.0 ? power_w_ / params_.efficiency : power_w_ * params_.efficiency;
  }
  [[nodiscard]] const MotorParams& params() const noexcept { return params_; }

 private:
  MotorParams params_;
  // Per-tick constants, computed once from params_ with the same expressions (so the same
  // doubles) as the per-tick formulas they replace.
  double lag_alpha_;      // 1 − exp(−W_b·dt): the exact zero-order-hold coefficient
  double nm_per_volt_;    // K_t·K/R
  double no_load_rad_s_;  // bus voltage / hub back-EMF constant
  double stall_nm_;       // nm_per_volt · U_max
  double torque_nm_ = 0.0;
  double input_v_ = 0.0;
  double current_a_ = 0.0;
  double power_w_ = 0.0;
};

// Inline: called once per simulator tick, so that it is inlined into Simulator::step.
inline void Motor::step(double torque_command_nm, double wheel_speed_rad_s) noexcept {
  const double cmd = std::clamp(torque_command_nm, params_.min_torque_nm, params_.max_torque_nm);
  if (params_.kind == MotorKind::FirstOrderLag) {
    // Ho eq (13), exact ZOH discretisation of W_b/(s + W_b): stable for any W_b·dt.
    torque_nm_ += lag_alpha_ * (cmd - torque_nm_);
    if (params_.max_power_w > 0.0) {
      const double w = std::abs(wheel_speed_rad_s);
      if (w * std::abs(torque_nm_) > params_.max_power_w) {
        torque_nm_ = std::copysign(params_.max_power_w / w, torque_nm_);
      }
    }
  } else {
    const MotorParams& p = params_;
    // Steady standstill map T = K_t·K·U/R inverted: the command picks the driver voltage.
    input_v_ = std::clamp(cmd / nm_per_volt_, p.input_min_v, p.input_max_v);
    // Fan eqs (3.7), (3.12), (3.13): i = (K·U − K_b·ω)/R; the bridge cannot sink current.
    current_a_ =
        std::max(0.0, (p.amplifier_gain * input_v_ - p.back_emf_v_s_rad * wheel_speed_rad_s) /
                          p.resistance_ohm);
    double torque = p.torque_constant_nm_a * current_a_;
    // Supply limit: the available torque falls to zero where the hub's back-EMF reaches the
    // bus voltage (Fan Fig. 2.14: the wheel speed saturates near 23 rad/s).
    const double envelope_nm = stall_nm_ * std::max(0.0, 1.0 - wheel_speed_rad_s / no_load_rad_s_);
    torque = std::min(torque, envelope_nm);
    current_a_ = torque / p.torque_constant_nm_a;
    torque_nm_ = torque;
  }
  power_w_ = torque_nm_ * wheel_speed_rad_s;
}

}  // namespace ebike::sim
