// The fixed-point half of the conversions between the C structs of the plugin ABI
// (ebike/plugin/abi.h) and the law interface types: ebike_*_q <-> law::Assist*<fixed::Numerics>
// and, for the CVT drivetrain (ABI 1.1), ebike_cvt_*_q <-> CvtInputFixed / CvtSeedFixed
// (cvt_io_q.hpp) and fixed::cvt::Command.
// One copy for the host (StrategyInstance, through abi_convert.hpp, which adds the float half)
// and for the built-in plugins' fixed paths (plugins/builtin/fixed/), which are cross-built
// with -mgeneral-regs-only (docs/codegen.md, "Plugins") and so cannot see the float half.
//
// Conventions
// - No floating point here or in what this includes: the fixed core, the law interface and
//   the C ABI header (which declares the f64 structs; nothing here touches them).
// - Header-only, noexcept, no allocation: used on the control thread.
// - The raw Q words, unchanged (Q::raw() / Q::from_raw(); from_raw saturates the one value
//   outside ±(2^31−1), INT32_MIN, to −(2^31−1) as every Q operation does). The crank angle is a
//   binary angle (one turn), its raw word the bam32.
// - Flags: any non-zero byte is true; true is written as 1. The CVT estimator mode is copied as
//   its byte (an unknown value stays unknown: the law treats anything but kStandstill alike).
#pragma once

#include <cstdint>

#include "ebike/fixed/cvt/signals.hpp"
#include "ebike/fixed/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/pluginhost/cvt_io_q.hpp"

namespace ebike::pluginhost::abi {

using FixedInput = law::AssistInput<fixed::Numerics>;
using FixedCommand = law::AssistCommand<fixed::Numerics>;
using FixedSeed = law::AssistSeed<fixed::Numerics>;

inline std::uint8_t flag(bool b) noexcept { return b ? std::uint8_t{1} : std::uint8_t{0}; }

namespace detail {

// The fields that are the same bytes in both numerics (flags, level, the estimator's fault bits
// and mode), so that the float half (abi_convert.hpp) and this one cannot drift apart. Only
// integer and bool copies: no floating point even when instantiated with the f64 structs.
template <class CInput, class LawInput>
void controls_to_c(const LawInput& in, CInput& o) noexcept {
  o.assist_level = in.assist_level;
  o.brake = flag(in.brake);
  o.walk = flag(in.walk);
  o.estimate_valid = flag(in.estimate_valid);
}
template <class LawInput, class CInput>
void controls_from_c(const CInput& in, LawInput& o) noexcept {
  o.assist_level = in.assist_level;
  o.brake = in.brake != 0;
  o.walk = in.walk != 0;
  o.estimate_valid = in.estimate_valid != 0;
}
template <class CInput, class HostInput>
void cvt_controls_to_c(const HostInput& in, CInput& o) noexcept {
  o.estimator_fault_bits = in.estimate.fault_bits;
  o.estimator_mode = static_cast<std::uint8_t>(in.estimate.mode);
  o.estimate_valid = flag(in.estimate.valid);
  o.assist_level = in.assist_level;
  o.brake = flag(in.brake);
}
template <class HostInput, class CInput>
void cvt_controls_from_c(const CInput& in, HostInput& o) noexcept {
  o.estimate.mode = static_cast<decltype(o.estimate.mode)>(in.estimator_mode);
  o.estimate.valid = in.estimate_valid != 0;
  o.estimate.fault_bits = in.estimator_fault_bits;
  o.assist_level = in.assist_level;
  o.brake = in.brake != 0;
}

}  // namespace detail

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
  detail::controls_to_c(in, o);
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
  detail::controls_from_c(in, o);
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
  detail::cvt_controls_to_c(in, o);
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
  o.dt_s = fc::Duration::from_raw(in.dt_s_q0_31);
  detail::cvt_controls_from_c(in, o);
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
