// Fixed-point safety limiter: the float reference (core_float/src/safety_limiter.cpp) step by
// step. Integer arithmetic only; the only constants are consteval Q literals.
#include "ebike/fixed/safety_limiter.hpp"

#include <cstdint>

namespace ebike::fixed {

namespace {

using law::SafetyFault;
using Torque = Numerics::Torque;
using Speed = Numerics::Speed;

constexpr Speed kWalkSpeedLegalMaxMps{6.0 / 3.6};  // EN 15194 walk assist limit
constexpr Q16_15 kCutoffDistanceLegalMaxM{2.0};    // EN 15194 cut-off distance

// round(a × b / c) to nearest, ties away from zero, saturated to a 32-bit raw word.
// Requires |a|, |b| ≤ 2^31 (the product fits in 63 bits) and c > 0.
constexpr std::int32_t mul_div_raw(std::int64_t a, std::int64_t b, std::int64_t c) noexcept {
  const std::int64_t product = a * b;
  const bool negative = product < 0;
  const std::uint64_t magnitude = negative ? std::uint64_t{0} - static_cast<std::uint64_t>(product)
                                           : static_cast<std::uint64_t>(product);
  const auto divisor = static_cast<std::uint64_t>(c);
  std::uint64_t quotient = magnitude / divisor;
  const std::uint64_t remainder = magnitude % divisor;
  if (remainder >= divisor - remainder) ++quotient;  // 2·r ≥ c, without overflow
  const auto q = static_cast<std::int64_t>(quotient > static_cast<std::uint64_t>(detail::kRawMax)
                                               ? static_cast<std::uint64_t>(detail::kRawMax)
                                               : quotient);
  return detail::saturate(negative ? -q : q);
}
static_assert(mul_div_raw(3, 5, 2) == 8);    // 7.5 → 8
static_assert(mul_div_raw(-3, 5, 2) == -8);  // sign-symmetric
static_assert(mul_div_raw(1, 1, 3) == 0);
static_assert(mul_div_raw(std::int64_t{1} << 31, std::int64_t{1} << 31, 1) == detail::kRawMax);

template <int I, int F>
constexpr bool within(Q<I, F> x, Q<I, F> limit) noexcept {
  return abs(x) <= limit;
}

// Torque envelope of a linear fade: full torque up to (limit - band), zero at and above limit.
constexpr Torque fade_envelope_nm(Speed speed_mps, Speed limit_mps, Speed band_mps,
                                  Torque full_nm) noexcept {
  if (speed_mps >= limit_mps) return Torque::zero();
  if (band_mps.raw() <= 0) return full_nm;
  const Torque envelope =
      Torque::from_raw(mul_div_raw(full_nm.raw(), (limit_mps - speed_mps).raw(), band_mps.raw()));
  return min(envelope, full_nm);
}

bool params_valid(const law::LimiterParams<Numerics>& p, Speed speed_limit_mps) noexcept {
  const auto positive = [](auto x) { return x.raw() > 0; };
  const auto non_negative = [](auto x) { return x.raw() >= 0; };
  return positive(speed_limit_mps) && non_negative(p.fade_band_mps) &&
         p.fade_band_mps < speed_limit_mps && positive(p.cadence_threshold_rad_s) &&
         positive(p.start_torque_nm) && non_negative(p.torque_start_max_speed_mps) &&
         non_negative(p.cutoff_ramp_s) && non_negative(p.cutoff_distance_m) &&
         p.cutoff_distance_m <= kCutoffDistanceLegalMaxM && positive(p.rise_rate_nm_s) &&
         positive(p.fall_rate_nm_s) && positive(p.walk_max_speed_mps) &&
         p.walk_max_speed_mps <= kWalkSpeedLegalMaxMps && non_negative(p.walk_fade_band_mps) &&
         p.walk_fade_band_mps < p.walk_max_speed_mps && non_negative(p.walk_max_torque_nm) &&
         positive(p.max_torque_nm) && p.walk_max_torque_nm <= p.max_torque_nm &&
         positive(p.max_power_w) && positive(p.wheel_radius_m) && positive(p.max_pedal_torque_nm) &&
         positive(p.max_cadence_rad_s) && positive(p.max_wheel_speed_mps) && positive(p.max_dt_s) &&
         positive(p.max_command_nm) && p.max_torque_nm <= p.max_command_nm &&
         positive(p.max_estimate_torque_nm) && positive(p.max_estimate_gradient_rad) &&
         // Saturated parameters would defeat the "saturated input is implausible" rule.
         p.max_pedal_torque_nm < Torque::max() &&
         p.max_cadence_rad_s < Numerics::AngularSpeed::max() &&
         p.max_wheel_speed_mps < Speed::max() && p.max_dt_s < Numerics::Duration::max() &&
         p.max_command_nm < Torque::max() && p.max_estimate_torque_nm < Torque::max() &&
         p.max_estimate_gradient_rad < Numerics::Gradient::max();
}

}  // namespace

SafetyLimiter::SafetyLimiter(const Params& params) noexcept
    : params_(params),
      speed_limit_mps_(law::profile_speed_limit_mps<Numerics>(params.speed_profile)),
      power_radius_wm_(mul<Q16_15>(params.max_power_w, params.wheel_radius_m)),
      cutoff_distance_m_(q_cast<Distance>(params.cutoff_distance_m)),
      config_fault_(!params_valid(params, speed_limit_mps_)) {
  if (config_fault_) latched_faults_ = SafetyFault::kBadConfig;
}

SafetyFault SafetyLimiter::validate(const law::AssistInput<Numerics>& in,
                                    law::AssistCommand<Numerics> requested) const noexcept {
  SafetyFault f = SafetyFault::kNone;
  if (!within(in.pedal_torque_nm, params_.max_pedal_torque_nm)) f |= SafetyFault::kBadPedalTorque;
  // The crank angle is a binary angle: every word is a valid angle (kBadCrankAngle is float-only).
  if (!within(in.cadence_rad_s, params_.max_cadence_rad_s)) f |= SafetyFault::kBadCadence;
  if (!within(in.wheel_speed_mps, params_.max_wheel_speed_mps)) f |= SafetyFault::kBadWheelSpeed;
  if (!(in.dt_s.raw() > 0 && in.dt_s <= params_.max_dt_s)) f |= SafetyFault::kBadDt;
  if (in.assist_level > law::kMaxAssistLevel) f |= SafetyFault::kBadAssistLevel;
  if (in.estimate_valid && (!within(in.est_rider_torque_nm, params_.max_estimate_torque_nm) ||
                            !within(in.est_gradient_rad, params_.max_estimate_gradient_rad))) {
    f |= SafetyFault::kBadEstimate;
  }
  if (!within(requested.motor_torque_nm, params_.max_command_nm)) f |= SafetyFault::kBadCommand;
  return f;
}

bool SafetyLimiter::is_pedalling(const law::AssistInput<Numerics>& in) const noexcept {
  if (in.cadence_rad_s > params_.cadence_threshold_rad_s) return true;
  return params_.torque_start_enabled && in.pedal_torque_nm > params_.start_torque_nm &&
         in.wheel_speed_mps < params_.torque_start_max_speed_mps;
}

SafetyLimiter::Output SafetyLimiter::step(const law::AssistInput<Numerics>& in,
                                          law::AssistCommand<Numerics> requested) noexcept {
  if (config_fault_) {
    output_nm_ = Torque::zero();
    return {Torque::zero(), SafetyFault::kBadConfig, true, law::LimiterState::kLatched};
  }

  // 1. Validate; 2. latch hazardous faults.
  SafetyFault faults = validate(in, requested);
  if (law::is_hazardous(faults)) {
    latched_ = true;
    latched_faults_ |= faults;
  }
  if (latched_) {
    output_nm_ = Torque::zero();
    distance_since_stop_m_ = Distance::max();
    return {Torque::zero(), faults | latched_faults_, true, law::LimiterState::kLatched};
  }

  // 3. Distance rolled since pedalling stopped (saturating Q8_23 sum of |v|·dt).
  const bool pedalling = is_pedalling(in);
  if (pedalling) {
    distance_since_stop_m_ = Distance::zero();
  } else {
    distance_since_stop_m_ += mul<Distance>(abs(in.wheel_speed_mps), in.dt_s);
  }

  // 4. Brake: immediate zero.
  if (in.brake) {
    output_nm_ = Torque::zero();
    return {Torque::zero(), faults | SafetyFault::kBrake, false, law::LimiterState::kBraking};
  }

  // 5. Mode.
  law::LimiterState state = law::LimiterState::kCutoff;
  Torque target_nm = Torque::zero();
  Torque ceiling_nm = params_.max_torque_nm;
  Speed speed_limit_mps = speed_limit_mps_;
  Speed band_mps = params_.fade_band_mps;
  if (in.walk) {
    state = law::LimiterState::kWalk;
    faults |= SafetyFault::kWalk;
    ceiling_nm = params_.walk_max_torque_nm;
    speed_limit_mps = params_.walk_max_speed_mps;
    band_mps = params_.walk_fade_band_mps;
  } else if (pedalling && in.assist_level > 0) {
    state = law::LimiterState::kAssist;
  } else {
    if (!pedalling) faults |= SafetyFault::kNotPedalling;
    if (in.assist_level == 0) faults |= SafetyFault::kAssistOff;
  }
  const bool cutting = state == law::LimiterState::kCutoff;
  if (!cutting) {
    target_nm = clamp(requested.motor_torque_nm, Torque::zero(), ceiling_nm);
    if (target_nm != requested.motor_torque_nm) faults |= SafetyFault::kTorqueLimited;
  }

  // 6. Slew; the cut-off step is max_torque × dt / ramp (one rounded quotient).
  Torque out_nm = output_nm_;
  if (target_nm > out_nm) {
    out_nm = min(target_nm, out_nm + mul<Torque>(params_.rise_rate_nm_s, in.dt_s));
  } else if (target_nm < out_nm) {
    if (!cutting) {
      out_nm = max(target_nm, out_nm - mul<Torque>(params_.fall_rate_nm_s, in.dt_s));
    } else if (params_.cutoff_ramp_s.raw() <= 0) {
      out_nm = Torque::zero();
    } else {
      const Torque cut_step_nm = Torque::from_raw(
          mul_div_raw(params_.max_torque_nm.raw(), in.dt_s.raw(), params_.cutoff_ramp_s.raw()));
      out_nm = max(Torque::zero(), out_nm - cut_step_nm);
    }
  }
  if (out_nm != target_nm) faults |= SafetyFault::kSlewLimited;
  if (cutting && distance_since_stop_m_ >= cutoff_distance_m_) {
    if (out_nm > Torque::zero()) faults |= SafetyFault::kCutoffDistance;
    out_nm = Torque::zero();
  }

  // 7. Envelope: rated torque, speed fade, power. Power: torque ≤ (P·r) / v, with P·r in
  // Q16_15 and v in Q8_23: torque_raw = (P·r)_raw · 2^31 / v_raw (2^(23 - 15 + 23)).
  const Speed v_mps = in.wheel_speed_mps;
  if (!cutting) {
    if (v_mps >= speed_limit_mps) {
      faults |= SafetyFault::kOverSpeed;
    } else if (v_mps > speed_limit_mps - band_mps) {
      faults |= SafetyFault::kSpeedFade;
    }
  }
  out_nm = min(out_nm, fade_envelope_nm(v_mps, speed_limit_mps, band_mps, ceiling_nm));
  if (v_mps.raw() > 0) {
    const Torque power_envelope_nm =
        Torque::from_raw(mul_div_raw(power_radius_wm_.raw(), std::int64_t{1} << 31, v_mps.raw()));
    if (out_nm > power_envelope_nm) {
      out_nm = power_envelope_nm;
      faults |= SafetyFault::kPowerLimited;
    }
  }

  output_nm_ = out_nm;
  return {out_nm, faults, false, state};
}

void SafetyLimiter::rider_reset() noexcept {
  if (config_fault_) return;
  latched_ = false;
  latched_faults_ = SafetyFault::kNone;
  output_nm_ = Torque::zero();
  distance_since_stop_m_ = Distance::max();
}

void SafetyLimiter::seed(Torque torque_nm) noexcept {
  if (config_fault_ || latched_) {
    output_nm_ = Torque::zero();
    return;
  }
  output_nm_ = clamp(torque_nm, Torque::zero(), params_.max_torque_nm);
}

}  // namespace ebike::fixed
