// Host-only conversion of the law types between the float and the fixed numerics, and the
// pairing of every float law with its fixed twin. Uses host_convert.hpp (doubles): include it
// only from host targets that link both cores (tests, simulator, daemon); never from
// core_fixed/src.
//
// Conventions: from_double rounds to nearest and saturates, NaN -> 0 for parameters and
// NaN -> +max for measurements (from_measurement, host_convert.hpp);
// angles via angle_from_radians (the float laws bin the same counts, laws/common.hpp).
#pragma once

#include <cstddef>
#include <type_traits>
#include <utility>

#include "ebike/fixed/host_convert.hpp"
#include "ebike/fixed/laws/all.hpp"
#include "ebike/fixed/numerics.hpp"
#include "ebike/float/laws/all.hpp"
#include "ebike/float/numerics.hpp"
#include "ebike/law/params.hpp"

namespace ebike::fixed::host {

namespace detail {
template <class Out>
Out q(double v) noexcept {
  return from_double<Out>(v);
}
template <class Q>
law::LevelTable<Numerics> table(const law::LevelTable<flt::Numerics>& in) noexcept {
  law::LevelTable<Numerics> out{};
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = from_double<Q>(in[i]);
  return out;
}
template <class Q>
law::LevelTable<flt::Numerics> table_to_double(const law::LevelTable<Numerics>& in) noexcept {
  law::LevelTable<flt::Numerics> out{};
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = in[i].to_double();
  return out;
}
}  // namespace detail

inline law::AssistParams<Numerics> to_fixed(const law::AssistParams<flt::Numerics>& p) noexcept {
  using N = Numerics;
  law::AssistParams<N> o{};
  o.rated_torque_nm = detail::q<N::Torque>(p.rated_torque_nm);
  o.rated_power_w = detail::q<N::Power>(p.rated_power_w);
  o.ct_torque_nm = detail::q<N::Torque>(p.ct_torque_nm);
  o.pedal_peak_floor_nm = detail::q<N::Torque>(p.pedal_peak_floor_nm);
  o.cgpt_ref_torque_nm = detail::q<N::Torque>(p.cgpt_ref_torque_nm);
  o.standstill_timeout_s = detail::q<N::Duration>(p.standstill_timeout_s);
  o.proportional_ratio = detail::q<N::Ratio>(p.proportional_ratio);
  o.drivetrain_ratio = detail::q<N::Ratio>(p.drivetrain_ratio);
  o.wheel_radius_m = detail::q<N::Length>(p.wheel_radius_m);
  o.power_min_speed_mps = detail::q<N::Speed>(p.power_min_speed_mps);
  o.cadence_threshold_rad_s = detail::q<N::AngularSpeed>(p.cadence_threshold_rad_s);
  o.backpedal_cadence_rad_s = detail::q<N::AngularSpeed>(p.backpedal_cadence_rad_s);
  o.power_factor = detail::table<N::Ratio>(p.power_factor);
  o.torque_factor = detail::table<N::Ratio>(p.torque_factor);
  o.cadence_torque_fraction = detail::table<N::Ratio>(p.cadence_torque_fraction);
  o.emtb_sensitivity_per_nm = detail::table<N::Ratio>(p.emtb_sensitivity_per_nm);
  o.emtb_max_gain = detail::q<N::Ratio>(p.emtb_max_gain);
  o.walk_torque_nm = detail::q<N::Torque>(p.walk_torque_nm);
  o.chen_gain_speed_nm_s_per_m = detail::q<N::Ratio>(p.chen_gain_speed_nm_s_per_m);
  o.chen_gain_integral_nm_per_m = detail::q<N::Ratio>(p.chen_gain_integral_nm_per_m);
  o.chen_wind_nm_s2_per_m2 = detail::q<N::Ratio>(p.chen_wind_nm_s2_per_m2);
  o.chen_rolling_torque_nm = detail::q<N::Torque>(p.chen_rolling_torque_nm);
  o.chen_command_rate_per_s = detail::q<N::Ratio>(p.chen_command_rate_per_s);
  o.chen_target_speed_mps = detail::table<N::Speed>(p.chen_target_speed_mps);
  o.fan_equiv_mass_kg = detail::q<N::Ratio>(p.fan_equiv_mass_kg);
  o.fan_damping_n_s_m = detail::q<N::Ratio>(p.fan_damping_n_s_m);
  o.fan_thrust_per_volt_n_v = detail::q<N::Ratio>(p.fan_thrust_per_volt_n_v);
  o.fan_motor_nm_per_v = detail::q<N::Torque>(p.fan_motor_nm_per_v);
  o.fan_input_max_v = detail::q<N::Ratio>(p.fan_input_max_v);
  o.fan_rider_thrust_per_nm = detail::q<N::Ratio>(p.fan_rider_thrust_per_nm);
  o.fan_dob_bandwidth_rad_s = detail::q<N::AngularSpeed>(p.fan_dob_bandwidth_rad_s);
  o.fan_rc_sample_s = detail::q<N::Duration>(p.fan_rc_sample_s);
  o.fan_rc_effort = detail::q<N::Ratio>(p.fan_rc_effort);
  o.fan_rc_assist_ratio = detail::q<N::Ratio>(p.fan_rc_assist_ratio);
  o.handover_rate_per_s = detail::q<N::Ratio>(p.handover_rate_per_s);
  return o;
}

inline law::AssistParams<flt::Numerics> to_double(const law::AssistParams<Numerics>& p) noexcept {
  using N = Numerics;
  law::AssistParams<flt::Numerics> o{};
  o.rated_torque_nm = p.rated_torque_nm.to_double();
  o.rated_power_w = p.rated_power_w.to_double();
  o.ct_torque_nm = p.ct_torque_nm.to_double();
  o.pedal_peak_floor_nm = p.pedal_peak_floor_nm.to_double();
  o.cgpt_ref_torque_nm = p.cgpt_ref_torque_nm.to_double();
  o.standstill_timeout_s = p.standstill_timeout_s.to_double();
  o.proportional_ratio = p.proportional_ratio.to_double();
  o.drivetrain_ratio = p.drivetrain_ratio.to_double();
  o.wheel_radius_m = p.wheel_radius_m.to_double();
  o.power_min_speed_mps = p.power_min_speed_mps.to_double();
  o.cadence_threshold_rad_s = p.cadence_threshold_rad_s.to_double();
  o.backpedal_cadence_rad_s = p.backpedal_cadence_rad_s.to_double();
  o.power_factor = detail::table_to_double<N::Ratio>(p.power_factor);
  o.torque_factor = detail::table_to_double<N::Ratio>(p.torque_factor);
  o.cadence_torque_fraction = detail::table_to_double<N::Ratio>(p.cadence_torque_fraction);
  o.emtb_sensitivity_per_nm = detail::table_to_double<N::Ratio>(p.emtb_sensitivity_per_nm);
  o.emtb_max_gain = p.emtb_max_gain.to_double();
  o.walk_torque_nm = p.walk_torque_nm.to_double();
  o.chen_gain_speed_nm_s_per_m = p.chen_gain_speed_nm_s_per_m.to_double();
  o.chen_gain_integral_nm_per_m = p.chen_gain_integral_nm_per_m.to_double();
  o.chen_wind_nm_s2_per_m2 = p.chen_wind_nm_s2_per_m2.to_double();
  o.chen_rolling_torque_nm = p.chen_rolling_torque_nm.to_double();
  o.chen_command_rate_per_s = p.chen_command_rate_per_s.to_double();
  o.chen_target_speed_mps = detail::table_to_double<N::Speed>(p.chen_target_speed_mps);
  o.fan_equiv_mass_kg = p.fan_equiv_mass_kg.to_double();
  o.fan_damping_n_s_m = p.fan_damping_n_s_m.to_double();
  o.fan_thrust_per_volt_n_v = p.fan_thrust_per_volt_n_v.to_double();
  o.fan_motor_nm_per_v = p.fan_motor_nm_per_v.to_double();
  o.fan_input_max_v = p.fan_input_max_v.to_double();
  o.fan_rider_thrust_per_nm = p.fan_rider_thrust_per_nm.to_double();
  o.fan_dob_bandwidth_rad_s = p.fan_dob_bandwidth_rad_s.to_double();
  o.fan_rc_sample_s = p.fan_rc_sample_s.to_double();
  o.fan_rc_effort = p.fan_rc_effort.to_double();
  o.fan_rc_assist_ratio = p.fan_rc_assist_ratio.to_double();
  o.handover_rate_per_s = p.handover_rate_per_s.to_double();
  return o;
}

inline law::AssistInput<Numerics> to_fixed(const law::AssistInput<flt::Numerics>& in) noexcept {
  using N = Numerics;
  law::AssistInput<N> o{};
  // Measurements: a NaN saturates (out of range for the limiter) instead of reading as zero.
  o.pedal_torque_nm = from_measurement<N::Torque>(in.pedal_torque_nm);
  o.crank_angle = angle_from_radians(in.crank_angle);
  o.cadence_rad_s = from_measurement<N::AngularSpeed>(in.cadence_rad_s);
  o.wheel_speed_mps = from_measurement<N::Speed>(in.wheel_speed_mps);
  o.dt_s = from_measurement<N::Duration>(in.dt_s);
  o.assist_level = in.assist_level;
  o.brake = in.brake;
  o.walk = in.walk;
  o.estimate_valid = in.estimate_valid;
  o.est_rider_torque_nm = from_measurement<N::Torque>(in.est_rider_torque_nm);
  o.est_gradient_rad = from_measurement<N::Gradient>(in.est_gradient_rad);
  return o;
}

inline law::AssistInput<flt::Numerics> to_double(const law::AssistInput<Numerics>& in) noexcept {
  law::AssistInput<flt::Numerics> o{};
  o.pedal_torque_nm = in.pedal_torque_nm.to_double();
  o.crank_angle = to_radians(in.crank_angle);
  o.cadence_rad_s = in.cadence_rad_s.to_double();
  o.wheel_speed_mps = in.wheel_speed_mps.to_double();
  o.dt_s = in.dt_s.to_double();
  o.assist_level = in.assist_level;
  o.brake = in.brake;
  o.walk = in.walk;
  o.estimate_valid = in.estimate_valid;
  o.est_rider_torque_nm = in.est_rider_torque_nm.to_double();
  o.est_gradient_rad = in.est_gradient_rad.to_double();
  return o;
}

inline law::AssistCommand<Numerics> to_fixed(const law::AssistCommand<flt::Numerics>& c) noexcept {
  return {detail::q<Numerics::Torque>(c.motor_torque_nm)};
}
inline law::AssistCommand<flt::Numerics> to_double(const law::AssistCommand<Numerics>& c) noexcept {
  return {c.motor_torque_nm.to_double()};
}

inline law::AssistSeed<Numerics> to_fixed(const law::AssistSeed<flt::Numerics>& s) noexcept {
  return {to_fixed(s.last_command), to_fixed(s.last_input)};
}

// A float law and its fixed twin, with their common name.
template <class FloatLaw, class FixedLaw>
struct LawPair {
  using float_law = FloatLaw;
  using fixed_law = FixedLaw;
  static constexpr std::string_view name = FloatLaw::name;
  static_assert(FloatLaw::name == FixedLaw::name, "the two lists must be in the same order");
};

// Calls f(LawPair<flt::AllLaws::at<I>, fixed::AllLaws::at<I>>{}) for every law, in order:
//   for_each_law_pair([&](auto pair) {
//     using P = decltype(pair);
//     typename P::float_law f{params};
//     typename P::fixed_law x{to_fixed(params)};
//   });
template <class F>
void for_each_law_pair(F&& f) {
  static_assert(flt::AllLaws::size == AllLaws::size);
  [&]<std::size_t... I>(std::index_sequence<I...>) {
    (f(LawPair<flt::AllLaws::at<I>, AllLaws::at<I>>{}), ...);
  }
  (std::make_index_sequence<AllLaws::size>{});
}

}  // namespace ebike::fixed::host
