// Conversions between the C structs of the plugin ABI (ebike/plugin/abi.h) and the law
// interface types, for the host (StrategyInstance) and the built-in plugins' host halves: the
// float half here, the fixed half in abi_convert_q.hpp (included; float-free, so that the
// plugins' fixed paths include it alone).
//
// Conventions
// - Header-only, noexcept, no allocation: used on the control thread.
// - Float: field-by-field copies of doubles; the only change is the crank angle, wrapped into
//   [0, 2π) as abi.h promises (an angle already in range is passed bit for bit).
// - Fixed (abi_convert_q.hpp): the raw Q words, unchanged.
// - Flags: any non-zero byte is true; true is written as 1.
// - CVT drivetrain (ABI 1.1, ebike/pluginhost/cvt_io.hpp): the same rules. The float crank
//   angle (unwrapped in cvt::Estimate) is wrapped into [0, 2π). The estimator mode is copied as
//   its byte (an unknown value stays unknown: the law treats anything but kStandstill alike, in
//   both numerics).
#pragma once

#include <cmath>
#include <cstdint>

#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/pluginhost/abi_convert_q.hpp"
#include "ebike/pluginhost/cvt_io.hpp"

namespace ebike::pluginhost::abi {

using FloatInput = law::AssistInput<flt::Numerics>;
using FloatCommand = law::AssistCommand<flt::Numerics>;
using FloatSeed = law::AssistSeed<flt::Numerics>;

inline double wrap_turn_rad(double angle_rad) noexcept {
  constexpr double kTwoPi = 6.283185307179586476925;
  if (angle_rad >= 0.0 && angle_rad < kTwoPi) return angle_rad;
  if (!std::isfinite(angle_rad)) return angle_rad;  // the law sanitises non-finite inputs
  // fmod is exact (no rounding, whatever the magnitude: 1e300 rad too) and lies in
  // (-2π, 2π); only the shift of a negative remainder rounds, at most up to 2π itself.
  const double r = std::fmod(angle_rad, kTwoPi);
  const double wrapped = r < 0.0 ? r + kTwoPi : r;
  return wrapped >= kTwoPi ? 0.0 : wrapped;
}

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
  detail::controls_to_c(in, o);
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
  detail::controls_from_c(in, o);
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

// --- CVT drivetrain (ABI 1.1), float ---
inline ebike_cvt_input_f64 to_c(const CvtInputFloat& in) noexcept {
  const cvt::Estimate& e = in.estimate;
  ebike_cvt_input_f64 o{};
  o.cyclist_torque_nm = e.cyclist_torque_nm;
  o.cyclist_offset_nm = e.cyclist_offset_nm;
  o.cyclist_max_nm = e.cyclist_max_nm;
  o.cyclist_phase_rad = e.cyclist_phase_rad;
  o.crank_angle_rad = wrap_turn_rad(e.crank_angle_rad);
  o.crank_speed_rad_s = e.crank_speed_rad_s;
  o.wheel_speed_rad_s = e.wheel_speed_rad_s;
  o.bike_speed_mps = e.bike_speed_mps;
  o.mg1_speed_rad_s = e.mg1_speed_rad_s;
  o.gradient_rad = e.gradient_rad;
  o.dt_s = in.dt_s;
  detail::cvt_controls_to_c(in, o);
  return o;
}

inline CvtInputFloat from_c(const ebike_cvt_input_f64& in) noexcept {
  CvtInputFloat o{};
  cvt::Estimate& e = o.estimate;
  e.cyclist_torque_nm = in.cyclist_torque_nm;
  e.cyclist_offset_nm = in.cyclist_offset_nm;
  e.cyclist_max_nm = in.cyclist_max_nm;
  e.cyclist_phase_rad = in.cyclist_phase_rad;
  e.crank_angle_rad = in.crank_angle_rad;
  e.crank_speed_rad_s = in.crank_speed_rad_s;
  e.wheel_speed_rad_s = in.wheel_speed_rad_s;
  e.bike_speed_mps = in.bike_speed_mps;
  e.mg1_speed_rad_s = in.mg1_speed_rad_s;
  e.gradient_rad = in.gradient_rad;
  o.dt_s = in.dt_s;
  detail::cvt_controls_from_c(in, o);
  return o;
}

inline ebike_cvt_output_f64 to_c(const cvt::Command& c) noexcept {
  return ebike_cvt_output_f64{c.mg1_speed_target_rad_s, c.mg2_torque_target_nm};
}
inline cvt::Command from_c(const ebike_cvt_output_f64& c) noexcept {
  return cvt::Command{c.mg1_speed_target_rad_s, c.mg2_torque_target_nm};
}
inline ebike_cvt_seed_f64 to_c(const CvtSeedFloat& s) noexcept {
  return ebike_cvt_seed_f64{to_c(s.last_command), to_c(s.last_input)};
}
inline CvtSeedFloat from_c(const ebike_cvt_seed_f64& s) noexcept {
  return CvtSeedFloat{from_c(s.last_command), from_c(s.last_input)};
}

}  // namespace ebike::pluginhost::abi
