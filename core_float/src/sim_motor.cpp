#include "ebike/sim/motor.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::sim {

double fan_thrust_per_volt_n_v(const MotorParams& p, double wheel_radius_m) noexcept {
  // Fan eq (3.15): N = K·K_t/(R·r_F).
  return p.amplifier_gain * p.torque_constant_nm_a / (p.resistance_ohm * wheel_radius_m);
}

Motor::Motor(const MotorParams& params, double dt_s) noexcept
    : params_(params),
      lag_alpha_(1.0 - std::exp(-params.bandwidth_rad_s * dt_s)),
      nm_per_volt_(params.torque_constant_nm_a * params.amplifier_gain / params.resistance_ohm),
      no_load_rad_s_(params.bus_voltage_v / params.hub_back_emf_v_s_rad),
      stall_nm_(nm_per_volt_ * params.input_max_v) {}

// Motor::step and battery_power_w are inline in motor.hpp (per-tick path).

}  // namespace ebike::sim
