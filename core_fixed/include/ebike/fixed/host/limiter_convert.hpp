// Host-only conversions for the safety limiter: float parameters → Q parameters (the way a
// configuration reaches the fixed core) and a fixed LimitedCommand → float (telemetry, tests).
// Host-only: uses double and the float numerics; nothing in core_fixed/src includes it.
//
// Conventions: every field rounds to nearest and saturates (ebike/fixed/host_convert.hpp).
// A NaN parameter would convert to zero, which the fixed limiter may accept (e.g. a zero fade
// band), so a non-finite float field maps to a value the fixed limiter rejects (a negative
// limit, a zero rate): NaN configurations are kBadConfig in both cores.
#pragma once

#include <cmath>

#include "ebike/fixed/host_convert.hpp"
#include "ebike/fixed/numerics.hpp"
#include "ebike/float/numerics.hpp"
#include "ebike/law/safety.hpp"

namespace ebike::fixed::host {

namespace detail {
// Non-finite → a negative value: every field's validity check rejects negatives
// (torque_start_enabled aside, every numeric field must be ≥ 0 or > 0).
template <QFormat Out>
Out param_from_double(double value) noexcept {
  if (!std::isfinite(value)) return -Out::max();
  return from_double<Out>(value);
}
}  // namespace detail

inline law::LimiterParams<Numerics> to_fixed(const law::LimiterParams<flt::Numerics>& p) noexcept {
  using detail::param_from_double;
  using T = Numerics::Torque;
  using W = Numerics::AngularSpeed;
  using V = Numerics::Speed;
  using D = Numerics::Duration;
  using P = Numerics::Power;
  using L = Numerics::Length;
  using G = Numerics::Gradient;
  law::LimiterParams<Numerics> q;
  q.speed_profile = p.speed_profile;
  q.fade_band_mps = param_from_double<V>(p.fade_band_mps);
  q.cadence_threshold_rad_s = param_from_double<W>(p.cadence_threshold_rad_s);
  q.torque_start_enabled = p.torque_start_enabled;
  q.start_torque_nm = param_from_double<T>(p.start_torque_nm);
  q.torque_start_max_speed_mps = param_from_double<V>(p.torque_start_max_speed_mps);
  q.cutoff_ramp_s = param_from_double<D>(p.cutoff_ramp_s);
  q.cutoff_distance_m = param_from_double<L>(p.cutoff_distance_m);
  q.rise_rate_nm_s = param_from_double<T>(p.rise_rate_nm_s);
  q.fall_rate_nm_s = param_from_double<T>(p.fall_rate_nm_s);
  q.walk_max_speed_mps = param_from_double<V>(p.walk_max_speed_mps);
  q.walk_fade_band_mps = param_from_double<V>(p.walk_fade_band_mps);
  q.walk_max_torque_nm = param_from_double<T>(p.walk_max_torque_nm);
  q.max_torque_nm = param_from_double<T>(p.max_torque_nm);
  q.max_power_w = param_from_double<P>(p.max_power_w);
  q.wheel_radius_m = param_from_double<L>(p.wheel_radius_m);
  q.max_pedal_torque_nm = param_from_double<T>(p.max_pedal_torque_nm);
  q.max_cadence_rad_s = param_from_double<W>(p.max_cadence_rad_s);
  q.max_wheel_speed_mps = param_from_double<V>(p.max_wheel_speed_mps);
  q.max_dt_s = param_from_double<D>(p.max_dt_s);
  q.max_command_nm = param_from_double<T>(p.max_command_nm);
  q.max_estimate_torque_nm = param_from_double<T>(p.max_estimate_torque_nm);
  q.max_estimate_gradient_rad = param_from_double<G>(p.max_estimate_gradient_rad);
  return q;
}

// The values the fixed limiter holds, back in doubles: a float limiter built from these
// computes with exactly the fixed limiter's parameters (the equivalence harness uses this to
// separate arithmetic error from parameter representation).
inline law::LimiterParams<flt::Numerics> to_double(const law::LimiterParams<Numerics>& q) noexcept {
  law::LimiterParams<flt::Numerics> p;
  p.speed_profile = q.speed_profile;
  p.fade_band_mps = q.fade_band_mps.to_double();
  p.cadence_threshold_rad_s = q.cadence_threshold_rad_s.to_double();
  p.torque_start_enabled = q.torque_start_enabled;
  p.start_torque_nm = q.start_torque_nm.to_double();
  p.torque_start_max_speed_mps = q.torque_start_max_speed_mps.to_double();
  p.cutoff_ramp_s = q.cutoff_ramp_s.to_double();
  p.cutoff_distance_m = q.cutoff_distance_m.to_double();
  p.rise_rate_nm_s = q.rise_rate_nm_s.to_double();
  p.fall_rate_nm_s = q.fall_rate_nm_s.to_double();
  p.walk_max_speed_mps = q.walk_max_speed_mps.to_double();
  p.walk_fade_band_mps = q.walk_fade_band_mps.to_double();
  p.walk_max_torque_nm = q.walk_max_torque_nm.to_double();
  p.max_torque_nm = q.max_torque_nm.to_double();
  p.max_power_w = q.max_power_w.to_double();
  p.wheel_radius_m = q.wheel_radius_m.to_double();
  p.max_pedal_torque_nm = q.max_pedal_torque_nm.to_double();
  p.max_cadence_rad_s = q.max_cadence_rad_s.to_double();
  p.max_wheel_speed_mps = q.max_wheel_speed_mps.to_double();
  p.max_dt_s = q.max_dt_s.to_double();
  p.max_command_nm = q.max_command_nm.to_double();
  p.max_estimate_torque_nm = q.max_estimate_torque_nm.to_double();
  p.max_estimate_gradient_rad = q.max_estimate_gradient_rad.to_double();
  return p;
}

inline law::LimitedCommand<flt::Numerics> to_float(
    const law::LimitedCommand<Numerics>& c) noexcept {
  return {c.motor_torque_nm.to_double(), c.faults, c.latched, c.state};
}

}  // namespace ebike::fixed::host
