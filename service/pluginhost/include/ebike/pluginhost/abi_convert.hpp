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
// - CVT drivetrain (ABI 1.1, ebike/pluginhost/cvt_io.hpp): the same rules. The float crank
//   angle (unwrapped in cvt::Estimate) is wrapped into [0, 2π); the fixed one is already a
//   binary angle (one turn) and its raw word is the bam32. The estimator mode is copied as its
//   byte (an unknown value stays unknown: the law treats anything but kStandstill alike, in
//   both numerics).
#pragma once

#include <cmath>
#include <cstdint>

#include "ebike/fixed/numerics.hpp"
#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/pluginhost/cvt_io.hpp"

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
  // fmod is exact (no rounding, whatever the magnitude: 1e300 rad too) and lies in
  // (-2π, 2π); only the shift of a negative remainder rounds, at most up to 2π itself.
  const double r = std::fmod(angle_rad, kTwoPi);
  const double wrapped = r < 0.0 ? r + kTwoPi : r;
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
  o.estimator_fault_bits = e.fault_bits;
  o.estimator_mode = static_cast<std::uint8_t>(e.mode);
  o.estimate_valid = flag(e.valid);
  o.assist_level = in.assist_level;
  o.brake = flag(in.brake);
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
  e.mode = static_cast<cvt::EstimatorMode>(in.estimator_mode);
  e.valid = in.estimate_valid != 0;
  e.fault_bits = in.estimator_fault_bits;
  o.dt_s = in.dt_s;
  o.assist_level = in.assist_level;
  o.brake = in.brake != 0;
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

// --- CVT drivetrain (ABI 1.1), fixed ---
inline ebike_cvt_input_q to_c(const CvtInputFixed& in) noexcept {
  const fixed::cvt::Estimate& e = in.estimate;
  ebike_cvt_input_q o{};
  o.cyclist_torque_nm_q8_23 = e.cyclist_torque_nm.raw();
  o.cyclist_offset_nm_q8_23 = e.cyclist_offset_nm.raw();
  o.cyclist_max_nm_q8_23 = e.cyclist_max_nm.raw();
  o.cyclist_phase_rad_q3_28 = e.cyclist_phase_rad.raw();
  o.crank_angle_bam32 = e.crank_angle.raw();
  o.crank_speed_rad_s_q8_23 = e.crank_speed_rad_s.raw();
  o.wheel_speed_rad_s_q8_23 = e.wheel_speed_rad_s.raw();
  o.bike_speed_mps_q8_23 = e.bike_speed_mps.raw();
  o.mg1_speed_rad_s_q12_19 = e.mg1_speed_rad_s.raw();
  o.gradient_rad_q2_29 = e.gradient_rad.raw();
  o.dt_s_q0_31 = in.dt_s.raw();
  o.estimator_fault_bits = e.fault_bits;
  o.estimator_mode = static_cast<std::uint8_t>(e.mode);
  o.estimate_valid = flag(e.valid);
  o.assist_level = in.assist_level;
  o.brake = flag(in.brake);
  return o;
}

inline CvtInputFixed from_c(const ebike_cvt_input_q& in) noexcept {
  namespace fc = fixed::cvt;
  CvtInputFixed o{};
  fc::Estimate& e = o.estimate;
  e.cyclist_torque_nm = fc::Torque::from_raw(in.cyclist_torque_nm_q8_23);
  e.cyclist_offset_nm = fc::Torque::from_raw(in.cyclist_offset_nm_q8_23);
  e.cyclist_max_nm = fc::Torque::from_raw(in.cyclist_max_nm_q8_23);
  e.cyclist_phase_rad = fc::Phase::from_raw(in.cyclist_phase_rad_q3_28);
  e.crank_angle = fixed::BinaryAngle::from_raw(in.crank_angle_bam32);
  e.crank_speed_rad_s = fc::ShaftSpeed::from_raw(in.crank_speed_rad_s_q8_23);
  e.wheel_speed_rad_s = fc::ShaftSpeed::from_raw(in.wheel_speed_rad_s_q8_23);
  e.bike_speed_mps = fc::BikeSpeed::from_raw(in.bike_speed_mps_q8_23);
  e.mg1_speed_rad_s = fc::MotorSpeed::from_raw(in.mg1_speed_rad_s_q12_19);
  e.gradient_rad = fc::Gradient::from_raw(in.gradient_rad_q2_29);
  e.mode = static_cast<fc::EstimatorMode>(in.estimator_mode);
  e.valid = in.estimate_valid != 0;
  e.fault_bits = in.estimator_fault_bits;
  o.dt_s = fc::Duration::from_raw(in.dt_s_q0_31);
  o.assist_level = in.assist_level;
  o.brake = in.brake != 0;
  return o;
}

inline ebike_cvt_output_q to_c(const fixed::cvt::Command& c) noexcept {
  return ebike_cvt_output_q{c.mg1_speed_target_rad_s.raw(), c.mg2_torque_target_nm.raw()};
}
inline fixed::cvt::Command from_c(const ebike_cvt_output_q& c) noexcept {
  return fixed::cvt::Command{fixed::cvt::MotorSpeed::from_raw(c.mg1_speed_target_rad_s_q12_19),
                             fixed::cvt::Torque::from_raw(c.mg2_torque_target_nm_q8_23)};
}
inline ebike_cvt_seed_q to_c(const CvtSeedFixed& s) noexcept {
  return ebike_cvt_seed_q{to_c(s.last_command), to_c(s.last_input)};
}
inline CvtSeedFixed from_c(const ebike_cvt_seed_q& s) noexcept {
  return CvtSeedFixed{from_c(s.last_command), from_c(s.last_input)};
}

}  // namespace ebike::pluginhost::abi
