#include "ebike/sim/motor.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::sim {

double fan_thrust_per_volt_n_v(const MotorParams& p, double wheel_radius_m) noexcept {
  // Fan eq (3.15): N = K·K_t/(R·r_F).
  return p.amplifier_gain * p.torque_constant_nm_a / (p.resistance_ohm * wheel_radius_m);
}

Motor::Motor(const MotorParams& params, double dt_s) noexcept
    : params_(params), lag_alpha_(1.0 - std::exp(-params.bandwidth_rad_s * dt_s)) {}

void Motor::step(double torque_command_nm, double wheel_speed_rad_s) noexcept {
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
    const double nm_per_volt = p.torque_constant_nm_a * p.amplifier_gain / p.resistance_ohm;
    input_v_ = std::clamp(cmd / nm_per_volt, p.input_min_v, p.input_max_v);
    // Fan eqs (3.7), (3.12), (3.13): i = (K·U − K_b·ω)/R; the bridge cannot sink current.
    current_a_ = std::max(0.0, (p.amplifier_gain * input_v_ - p.back_emf_v_s_rad * wheel_speed_rad_s) /
                                   p.resistance_ohm);
    double torque = p.torque_constant_nm_a * current_a_;
    // Supply limit: the available torque falls to zero where the hub's back-EMF reaches the
    // bus voltage (Fan Fig. 2.14: the wheel speed saturates near 23 rad/s).
    const double no_load_rad_s = p.bus_voltage_v / p.hub_back_emf_v_s_rad;
    const double stall_nm = nm_per_volt * p.input_max_v;
    const double envelope_nm = stall_nm * std::max(0.0, 1.0 - wheel_speed_rad_s / no_load_rad_s);
    torque = std::min(torque, envelope_nm);
    current_a_ = torque / p.torque_constant_nm_a;
    torque_nm_ = torque;
  }
  power_w_ = torque_nm_ * wheel_speed_rad_s;
}

double Motor::battery_power_w() const noexcept {
  return power_w_ >= 0.0 ? power_w_ / params_.efficiency : power_w_ * params_.efficiency;
}

}  // namespace ebike::sim
