// Conversions between the C structs of the plugin ABI (ebike/plugin/abi.h) and the law
// interface types, for the host (StrategyInstance) and the built-in plugins.
//
// Conventions
// - Header-only, noexcept, no allocation: used on the control thread.
// - Float: field-by-field copies of doubles; the only change is the crank angle, wrapped into
//   [0, 2π) as abi.h promises (an angle already in range is passed bit for bit).
// - Fixed: the raw Q words, unchanged (Q::raw() / Q::from_raw(); from_raw saturates the one
//   value outside ±(2^31−1), INT32_MIN, to −(2^31−1) as every Q operation does).
// - Flags: any non-zero byte is true; true is written as 1.
#pragma once

#include <cmath>
#include <cstdint>

#include "ebike/fixed/numerics.hpp"
#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/plugin/abi.h"

namespace ebike::pluginhost::abi {

using FloatInput = law::AssistInput<flt::Numerics>;
using FixedInput = law::AssistInput<fixed::Numerics>;
using FloatCommand = law::AssistCommand<flt::Numerics>;
using FixedCommand = law::AssistCommand<fixed::Numerics>;
using FloatSeed = law::AssistSeed<flt::Numerics>;
using FixedSeed = law::AssistSeed<fixed::Numerics>;

inline double wrap_turn_rad(double angle_rad) noexcept {
  constexpr double kTwoPi = 6.283185307179586476925;
  if (angle_rad >= 0.0 && angle_rad < kTwoPi) return angle_rad;
  if (!std::isfinite(angle_rad)) return angle_rad;  // the law sanitises non-finite inputs
  const double wrapped = angle_rad - kTwoPi * std::floor(angle_rad / kTwoPi);
  return wrapped >= kTwoPi ? 0.0 : wrapped;
}

inline std::uint8_t flag(bool b) noexcept { return b ? std::uint8_t{1} : std::uint8_t{0}; }

// --- float ---
inline ebike_input_f64 to_c(const FloatInput& in) noexcept {
  ebike_input_f64 o{};
  o.pedal_torque_nm = in.pedal_torque_nm;
  o.crank_angle_rad = wrap_turn_rad(in.crank_angle);
  o.cadence_rad_s = in.cadence_rad_s;
  o.wheel_speed_mps = in.wheel_speed_mps;
  o.dt_s = in.dt_s;
  o.est_rider_torque_nm = in.est_rider_torque_nm;
  o.est_gradient_rad = in.est_gradient_rad;
  o.assist_level = in.assist_level;
  o.brake = flag(in.brake);
  o.walk = flag(in.walk);
  o.estimate_valid = flag(in.estimate_valid);
  return o;
}

inline FloatInput from_c(const ebike_input_f64& in) noexcept {
  FloatInput o{};
  o.pedal_torque_nm = in.pedal_torque_nm;
  o.crank_angle = in.crank_angle_rad;
  o.cadence_rad_s = in.cadence_rad_s;
  o.wheel_speed_mps = in.wheel_speed_mps;
  o.dt_s = in.dt_s;
  o.est_rider_torque_nm = in.est_rider_torque_nm;
  o.est_gradient_rad = in.est_gradient_rad;
  o.assist_level = in.assist_level;
  o.brake = in.brake != 0;
  o.walk = in.walk != 0;
  o.estimate_valid = in.estimate_valid != 0;
  return o;
}

inline ebike_output_f64 to_c(const FloatCommand& c) noexcept {
  return ebike_output_f64{c.motor_torque_nm};
}
inline FloatCommand from_c(const ebike_output_f64& c) noexcept {
  return FloatCommand{c.motor_torque_nm};
}
inline ebike_seed_f64 to_c(const FloatSeed& s) noexcept {
  return ebike_seed_f64{to_c(s.last_command), to_c(s.last_input)};
}
inline FloatSeed from_c(const ebike_seed_f64& s) noexcept {
  return FloatSeed{from_c(s.last_command), from_c(s.last_input)};
}

// --- fixed ---
inline ebike_input_q to_c(const FixedInput& in) noexcept {
  ebike_input_q o{};
  o.pedal_torque_nm_q8_23 = in.pedal_torque_nm.raw();
  o.crank_angle_bam32 = in.crank_angle.raw();
  o.cadence_rad_s_q8_23 = in.cadence_rad_s.raw();
  o.wheel_speed_mps_q8_23 = in.wheel_speed_mps.raw();
  o.dt_s_q0_31 = in.dt_s.raw();
  o.est_rider_torque_nm_q8_23 = in.est_rider_torque_nm.raw();
  o.est_gradient_rad_q2_29 = in.est_gradient_rad.raw();
  o.assist_level = in.assist_level;
  o.brake = flag(in.brake);
  o.walk = flag(in.walk);
  o.estimate_valid = flag(in.estimate_valid);
  return o;
}

inline FixedInput from_c(const ebike_input_q& in) noexcept {
  using N = fixed::Numerics;
  FixedInput o{};
  o.pedal_torque_nm = N::Torque::from_raw(in.pedal_torque_nm_q8_23);
  o.crank_angle = N::Angle::from_raw(in.crank_angle_bam32);
  o.cadence_rad_s = N::AngularSpeed::from_raw(in.cadence_rad_s_q8_23);
  o.wheel_speed_mps = N::Speed::from_raw(in.wheel_speed_mps_q8_23);
  o.dt_s = N::Duration::from_raw(in.dt_s_q0_31);
  o.est_rider_torque_nm = N::Torque::from_raw(in.est_rider_torque_nm_q8_23);
  o.est_gradient_rad = N::Gradient::from_raw(in.est_gradient_rad_q2_29);
  o.assist_level = in.assist_level;
  o.brake = in.brake != 0;
  o.walk = in.walk != 0;
  o.estimate_valid = in.estimate_valid != 0;
  return o;
}

inline ebike_output_q to_c(const FixedCommand& c) noexcept {
  return ebike_output_q{c.motor_torque_nm.raw()};
}
inline FixedCommand from_c(const ebike_output_q& c) noexcept {
  return FixedCommand{fixed::Numerics::Torque::from_raw(c.motor_torque_nm_q8_23)};
}
inline ebike_seed_q to_c(const FixedSeed& s) noexcept {
  return ebike_seed_q{to_c(s.last_command), to_c(s.last_input)};
}
inline FixedSeed from_c(const ebike_seed_q& s) noexcept {
  return FixedSeed{from_c(s.last_command), from_c(s.last_input)};
}

}  // namespace ebike::pluginhost::abi
