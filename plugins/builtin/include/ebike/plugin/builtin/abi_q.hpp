// The Q-format half of the plugin ABI conversions (ebike/plugin/abi.h <-> the fixed core's
// types) for the built-in plugins' fixed paths: the translation units that are cross-built
// with -mgeneral-regs-only (docs/codegen.md, "Plugins").
//
// Conventions
// - No floating point anywhere in this header or in what it includes (abi.h declares the f64
//   structs, but nothing here touches them): only the fixed core and the C ABI header.
// - The same rules as the host's ebike/pluginhost/abi_convert.hpp, which cannot be included
//   here (it also converts the f64 structs and pulls in the float core): raw Q words unchanged
//   (Q::from_raw saturates INT32_MIN to -(2^31-1) as every Q operation does), any non-zero
//   flag byte is true, the CVT estimator mode copied as its byte. tests/plugins/
//   builtin_fixed_path_test.cpp checks that both give the same values for the same words.
// - Header-only, noexcept, no allocation: control thread.
#pragma once

#include <cstdint>

#include "ebike/fixed/cvt/signals.hpp"
#include "ebike/fixed/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/plugin/abi.h"

namespace ebike::builtin::abi_q {

using FixedInput = law::AssistInput<fixed::Numerics>;
using FixedCommand = law::AssistCommand<fixed::Numerics>;
using FixedSeed = law::AssistSeed<fixed::Numerics>;

// What a CVT strategy's fixed path sees (the fixed half of ebike/pluginhost/cvt_io.hpp).
struct CvtInput {
  fixed::cvt::Estimate estimate{};
  fixed::cvt::Duration dt_s{};
  std::uint8_t assist_level = 0;
  bool brake = false;
};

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

inline FixedCommand from_c(const ebike_output_q& c) noexcept {
  return FixedCommand{fixed::Numerics::Torque::from_raw(c.motor_torque_nm_q8_23)};
}

inline ebike_output_q to_c(const FixedCommand& c) noexcept {
  return ebike_output_q{c.motor_torque_nm.raw()};
}

inline FixedSeed from_c(const ebike_seed_q& s) noexcept {
  return FixedSeed{from_c(s.last_command), from_c(s.last_input)};
}

inline CvtInput from_c(const ebike_cvt_input_q& in) noexcept {
  namespace fc = fixed::cvt;
  CvtInput o{};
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

}  // namespace ebike::builtin::abi_q
