// Default assist parameters of the fixed core, as compile-time Q literals (no floating point
// reaches the object code). Equal, field by field, to
// fixed::host::to_fixed(flt::default_assist_params()) (tests/laws/params_test.cpp); the
// sources of each number are cited in ebike/float/laws/defaults.hpp.
//
// Conventions: formats of fixed::Numerics (Torque/Ratio/Speed/AngularSpeed Q8_23, Power and
// Length Q16_15, Duration Q0_31).
#pragma once

#include "ebike/fixed/numerics.hpp"
#include "ebike/law/params.hpp"

namespace ebike::fixed {

using AssistParams = law::AssistParams<Numerics>;

constexpr AssistParams default_assist_params() noexcept {
  using T = Numerics::Torque;
  using R = Numerics::Ratio;
  AssistParams p{};
  p.rated_torque_nm = T{45.0L};
  p.rated_power_w = Numerics::Power{250.0L};
  p.ct_torque_nm = T{45.0L};
  p.pedal_peak_floor_nm = T{15.0L};
  p.cgpt_ref_torque_nm = T{25.0L};
  p.standstill_timeout_s = Numerics::Duration{0.5L};
  p.proportional_ratio = R{1.0L};
  p.drivetrain_ratio = R{0.82L};
  p.wheel_radius_m = Numerics::Length{0.35L};
  p.power_min_speed_mps = Numerics::Speed{1.0L};
  p.cadence_threshold_rad_s = Numerics::AngularSpeed{1.0L};
  p.backpedal_cadence_rad_s = Numerics::AngularSpeed{0.5L};
  p.power_factor = {R{0.0L}, R{0.5L}, R{1.0L}, R{1.5L}, R{2.0L}, R{3.0L}};
  p.torque_factor = {R{0.0L}, R{0.5L}, R{1.0L}, R{1.5L}, R{2.0L}, R{3.0L}};
  p.cadence_torque_fraction = {R{0.0L}, R{0.2L}, R{0.4L}, R{0.6L}, R{0.8L}, R{1.0L}};
  p.emtb_sensitivity_per_nm = {R{0.0L}, R{0.02L}, R{0.035L}, R{0.05L}, R{0.07L}, R{0.1L}};
  p.emtb_max_gain = R{4.0L};
  p.walk_torque_nm = T{10.0L};
  p.chen_gain_speed_nm_s_per_m = R{-1.9495L};
  p.chen_gain_integral_nm_per_m = R{0.1518L};
  p.chen_wind_nm_s2_per_m2 = R{0.0620718L};
  p.chen_rolling_torque_nm = T{1.0080L * 9.8L};
  p.chen_command_rate_per_s = R{1.0L};
  {
    using S = Numerics::Speed;
    p.chen_target_speed_mps = {S{0.0L},         S{5.0L / 3.6L},  S{10.0L / 3.6L},
                               S{15.0L / 3.6L}, S{20.0L / 3.6L}, S{25.0L / 3.6L}};
  }
  p.fan_equiv_mass_kg = R{112.86531L};
  p.fan_damping_n_s_m = R{1.5341224L};
  p.fan_thrust_per_volt_n_v = R{18.428571L};
  p.fan_motor_nm_per_v = T{6.45L};
  p.fan_input_max_v = R{5.0L};
  p.fan_rider_thrust_per_nm = R{1.6666667L};
  p.fan_dob_bandwidth_rad_s = Numerics::AngularSpeed{1.0L};
  p.fan_rc_sample_s = Numerics::Duration{0.05L};
  p.fan_rc_effort = R{1.0L};
  p.fan_rc_assist_ratio = R{1.0L};
  p.handover_rate_per_s = R{5.0L};
  return p;
}

}  // namespace ebike::fixed
