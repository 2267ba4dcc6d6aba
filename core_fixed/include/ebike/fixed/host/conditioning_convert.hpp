// Host-only conversions for the conditioning stage: float parameters → Q parameters (the
// way a configuration reaches the fixed core), the Q parameters back in doubles (so that a
// float stage computes with exactly the fixed stage's values), and a fixed ConditionedInput
// → float (telemetry, tests). Host-only: nothing in core_fixed/src includes it.
//
// Conventions: every physical field rounds to nearest and saturates
// (ebike/fixed/host_convert.hpp); a non-finite field maps to a value the fixed validity check
// rejects (a negative one), so a NaN configuration is kBadConfig in both cores. Integer
// fields are copied.
#pragma once

#include <cmath>
#include <type_traits>

#include "ebike/fixed/host/limiter_convert.hpp"
#include "ebike/fixed/host_convert.hpp"
#include "ebike/fixed/numerics.hpp"
#include "ebike/float/numerics.hpp"
#include "ebike/law/conditioning.hpp"

namespace ebike::fixed::host {

namespace detail {
// Copies every integer field and applies `f` to the physical ones.
template <class To, class From, class Convert>
To convert_conditioning(const From& p, Convert&& f) noexcept {
  To q;
  q.open_below_counts = p.open_below_counts;
  q.short_above_counts = p.short_above_counts;
  q.electrical_set_ms = p.electrical_set_ms;
  q.electrical_clear_ms = p.electrical_clear_ms;
  q.nominal_zero_counts = p.nominal_zero_counts;
  q.zero_min_counts = p.zero_min_counts;
  q.zero_max_counts = p.zero_max_counts;
  q.zero_learn_ms = p.zero_learn_ms;
  q.drift_band_counts = p.drift_band_counts;
  q.drift_quiet_ms = p.drift_quiet_ms;
  q.drift_rate_x256_per_s = p.drift_rate_x256_per_s;
  for (std::size_t i = 0; i < law::kMaxCalibrationPoints; ++i) {
    q.calibration[i].counts_above_zero = p.calibration[i].counts_above_zero;
    f(q.calibration[i].torque_nm, p.calibration[i].torque_nm);
  }
  q.calibration_points = p.calibration_points;
  q.filter_tau_us = p.filter_tau_us;
  f(q.stuck_torque_nm, p.stuck_torque_nm);
  q.no_cadence_ms = p.no_cadence_ms;
  f(q.stuck_ripple_nm, p.stuck_ripple_nm);
  q.stuck_turns = p.stuck_turns;
  q.pas_edges_per_rev = p.pas_edges_per_rev;
  q.pas_trust_edges = p.pas_trust_edges;
  q.pas_rate_edges = p.pas_rate_edges;
  q.pas_stop_floor_ms = p.pas_stop_floor_ms;
  q.pas_stop_max_ms = p.pas_stop_max_ms;
  q.pas_stop_period_factor = p.pas_stop_period_factor;
  f(q.pas_stop_distance_m, p.pas_stop_distance_m);
  q.vibration_clear_ms = p.vibration_clear_ms;
  q.wheel_source = p.wheel_source;
  q.wheel_edges_per_rev = p.wheel_edges_per_rev;
  f(q.wheel_radius_m, p.wheel_radius_m);
  q.wheel_rate_edges = p.wheel_rate_edges;
  q.wheel_stop_max_ms = p.wheel_stop_max_ms;
  q.wheel_stop_period_factor = p.wheel_stop_period_factor;
  f(q.max_accel_mps2, p.max_accel_mps2);
  f(q.jump_margin_mps, p.jump_margin_mps);
  q.jump_accept_after = p.jump_accept_after;
  q.wheel_lost_ms = p.wheel_lost_ms;
  f(q.wheel_lost_torque_nm, p.wheel_lost_torque_nm);
  q.wheel_clear_ms = p.wheel_clear_ms;
  q.hall_invalid_set_ms = p.hall_invalid_set_ms;
  f(q.limp_scale, p.limp_scale);
  f(q.max_wheel_per_crank, p.max_wheel_per_crank);
  q.info_clear_ms = p.info_clear_ms;
  q.crank_interpolate = p.crank_interpolate;
  q.crank_abs_counts_per_rev = p.crank_abs_counts_per_rev;
  q.crank_abs_zero_counts = p.crank_abs_zero_counts;
  return q;
}
}  // namespace detail

inline law::ConditioningParams<Numerics> to_fixed(
    const law::ConditioningParams<flt::Numerics>& p) noexcept {
  return detail::convert_conditioning<law::ConditioningParams<Numerics>>(
      p, [](auto& out, double in) {
        out = detail::param_from_double<std::remove_reference_t<decltype(out)>>(in);
      });
}

inline law::ConditioningParams<flt::Numerics> to_double(
    const law::ConditioningParams<Numerics>& q) noexcept {
  return detail::convert_conditioning<law::ConditioningParams<flt::Numerics>>(
      q, [](double& out, auto in) { out = in.to_double(); });
}

inline law::ConditionedInput<flt::Numerics> to_float(
    const law::ConditionedInput<Numerics>& c) noexcept {
  law::ConditionedInput<flt::Numerics> f;
  f.input.pedal_torque_nm = c.input.pedal_torque_nm.to_double();
  f.input.crank_angle = c.input.crank_angle.to_radians();
  f.input.cadence_rad_s = c.input.cadence_rad_s.to_double();
  f.input.wheel_speed_mps = c.input.wheel_speed_mps.to_double();
  f.input.dt_s = c.input.dt_s.to_double();
  f.input.assist_level = c.input.assist_level;
  f.input.brake = c.input.brake;
  f.input.walk = c.input.walk;
  f.faults = c.faults;
  f.assist_scale = c.assist_scale.to_double();
  f.cadence_trusted = c.cadence_trusted;
  f.zero_x256 = c.zero_x256;
  f.crank_edges = c.crank_edges;
  f.speed_bounded = c.speed_bounded;
  return f;
}

}  // namespace ebike::fixed::host
