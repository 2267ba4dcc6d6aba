// Float reference implementation of the safety limiter. The fixed core mirrors it step by
// step (core_fixed/src/safety_limiter.cpp); keep the two in the same order.
#include "ebike/float/safety_limiter.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::flt {

namespace {

using law::SafetyFault;

// Distance since pedalling stopped saturates here (the fixed core's Q8_23 accumulator range),
// so the two cores report the same value once the bike has coasted a long way.
constexpr double kDistanceCapM = 256.0;
constexpr double kWalkSpeedLegalMaxMps = 6.0 / 3.6;  // EN 15194 walk assist limit
constexpr double kCutoffDistanceLegalMaxM = 2.0;     // EN 15194 cut-off distance

bool finite_positive(double x) noexcept { return std::isfinite(x) && x > 0.0; }
bool finite_non_negative(double x) noexcept { return std::isfinite(x) && x >= 0.0; }
// |x| <= limit, false for NaN and infinities.
bool within(double x, double limit) noexcept { return std::isfinite(x) && std::fabs(x) <= limit; }

// Torque envelope of a linear fade: full torque up to (limit - band), zero at and above limit.
double fade_envelope_nm(double speed_mps, double limit_mps, double band_mps,
                        double full_nm) noexcept {
  if (speed_mps >= limit_mps) return 0.0;
  if (band_mps <= 0.0) return full_nm;
  const double envelope = full_nm * (limit_mps - speed_mps) / band_mps;
  return std::min(envelope, full_nm);
}

bool params_valid(const law::LimiterParams<Numerics>& p, double speed_limit_mps) noexcept {
  return finite_positive(speed_limit_mps) && finite_non_negative(p.fade_band_mps) &&
         p.fade_band_mps < speed_limit_mps && finite_positive(p.cadence_threshold_rad_s) &&
         finite_positive(p.start_torque_nm) && finite_non_negative(p.torque_start_max_speed_mps) &&
         finite_non_negative(p.cutoff_ramp_s) && finite_non_negative(p.cutoff_distance_m) &&
         p.cutoff_distance_m <= kCutoffDistanceLegalMaxM && finite_positive(p.rise_rate_nm_s) &&
         finite_positive(p.fall_rate_nm_s) && finite_positive(p.walk_max_speed_mps) &&
         p.walk_max_speed_mps <= kWalkSpeedLegalMaxMps &&
         finite_non_negative(p.walk_fade_band_mps) && p.walk_fade_band_mps < p.walk_max_speed_mps &&
         finite_non_negative(p.walk_max_torque_nm) && finite_positive(p.max_torque_nm) &&
         p.walk_max_torque_nm <= p.max_torque_nm && finite_positive(p.max_power_w) &&
         finite_positive(p.wheel_radius_m) && finite_positive(p.max_pedal_torque_nm) &&
         finite_positive(p.max_cadence_rad_s) && finite_positive(p.max_wheel_speed_mps) &&
         finite_positive(p.max_dt_s) && finite_positive(p.max_command_nm) &&
         p.max_torque_nm <= p.max_command_nm && finite_positive(p.max_estimate_torque_nm) &&
         finite_positive(p.max_estimate_gradient_rad);
}

}  // namespace

SafetyLimiter::SafetyLimiter(const Params& params) noexcept
    : params_(params),
      speed_limit_mps_(law::profile_speed_limit_mps<Numerics>(params.speed_profile)),
      power_radius_wm_(params.max_power_w * params.wheel_radius_m),
      config_fault_(!params_valid(params, speed_limit_mps_)),
      // Power-on counts as "stopped long ago": no assist before the rider pedals.
      distance_since_stop_m_(kDistanceCapM) {
  if (config_fault_) latched_faults_ = SafetyFault::kBadConfig;
}

SafetyFault SafetyLimiter::validate(const law::AssistInput<Numerics>& in,
                                    law::AssistCommand<Numerics> requested) const noexcept {
  SafetyFault f = SafetyFault::kNone;
  if (!within(in.pedal_torque_nm, params_.max_pedal_torque_nm)) f |= SafetyFault::kBadPedalTorque;
  if (!std::isfinite(in.crank_angle)) f |= SafetyFault::kBadCrankAngle;
  if (!within(in.cadence_rad_s, params_.max_cadence_rad_s)) f |= SafetyFault::kBadCadence;
  if (!within(in.wheel_speed_mps, params_.max_wheel_speed_mps)) f |= SafetyFault::kBadWheelSpeed;
  if (!(std::isfinite(in.dt_s) && in.dt_s > 0.0 && in.dt_s <= params_.max_dt_s))
    f |= SafetyFault::kBadDt;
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
    output_nm_ = 0.0;
    return {0.0, SafetyFault::kBadConfig, true, law::LimiterState::kLatched};
  }

  // 1. Validate; 2. latch hazardous faults. A latched limiter outputs zero and forgets the
  // ramp and the distance, so that after rider_reset() assist restarts from zero and only
  // once the rider pedals.
  SafetyFault faults = validate(in, requested);
  if (law::is_hazardous(faults)) {
    latched_ = true;
    latched_faults_ |= faults;
  }
  if (latched_) {
    output_nm_ = 0.0;
    distance_since_stop_m_ = kDistanceCapM;
    return {0.0, faults | latched_faults_, true, law::LimiterState::kLatched};
  }

  // 3. Distance rolled since pedalling stopped (reset while pedalling).
  const bool pedalling = is_pedalling(in);
  if (pedalling) {
    distance_since_stop_m_ = 0.0;
  } else {
    distance_since_stop_m_ =
        std::min(distance_since_stop_m_ + std::fabs(in.wheel_speed_mps) * in.dt_s, kDistanceCapM);
  }

  // 4. Brake: immediate zero (the ramp restarts from zero on release).
  if (in.brake) {
    output_nm_ = 0.0;
    return {0.0, faults | SafetyFault::kBrake, false, law::LimiterState::kBraking};
  }

  // 5. Mode: target torque, its ceiling and the speed envelope.
  law::LimiterState state = law::LimiterState::kCutoff;
  double target_nm = 0.0;
  double ceiling_nm = params_.max_torque_nm;
  double speed_limit_mps = speed_limit_mps_;
  double band_mps = params_.fade_band_mps;
  if (in.walk) {
    // Walk assist: the only assist without pedalling; capped at 6 km/h whether or not the
    // rider also pedals (the stricter rule wins while the button is held).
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
    target_nm = std::clamp(requested.motor_torque_nm, 0.0, ceiling_nm);
    if (target_nm != requested.motor_torque_nm) faults |= SafetyFault::kTorqueLimited;
  }

  // 6. Slew: rise and voluntary fall at the tuned rates; a cut-off falls at the fast ramp
  // (max torque to zero in cutoff_ramp_s) and is forced to zero by the distance backstop.
  double out_nm = output_nm_;
  if (target_nm > out_nm) {
    out_nm = std::min(target_nm, out_nm + params_.rise_rate_nm_s * in.dt_s);
  } else if (target_nm < out_nm) {
    if (!cutting) {
      out_nm = std::max(target_nm, out_nm - params_.fall_rate_nm_s * in.dt_s);
    } else if (params_.cutoff_ramp_s <= 0.0) {
      out_nm = 0.0;
    } else {
      out_nm = std::max(0.0, out_nm - params_.max_torque_nm * in.dt_s / params_.cutoff_ramp_s);
    }
  }
  if (out_nm != target_nm) faults |= SafetyFault::kSlewLimited;
  if (cutting && distance_since_stop_m_ >= params_.cutoff_distance_m) {
    if (out_nm > 0.0) faults |= SafetyFault::kCutoffDistance;
    out_nm = 0.0;
  }

  // 7. Envelope, applied after the slew so it is never exceeded: rated torque, speed fade,
  // power (torque × v / r ≤ P  ⇔  torque ≤ P·r / v).
  const double v_mps = in.wheel_speed_mps;
  if (!cutting) {
    if (v_mps >= speed_limit_mps) {
      faults |= SafetyFault::kOverSpeed;
    } else if (v_mps > speed_limit_mps - band_mps) {
      faults |= SafetyFault::kSpeedFade;
    }
  }
  out_nm = std::min(out_nm, fade_envelope_nm(v_mps, speed_limit_mps, band_mps, ceiling_nm));
  if (v_mps > 0.0) {
    const double power_envelope_nm = power_radius_wm_ / v_mps;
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
  output_nm_ = 0.0;
  distance_since_stop_m_ = kDistanceCapM;
}

void SafetyLimiter::seed(double torque_nm) noexcept {
  if (config_fault_ || latched_ || !std::isfinite(torque_nm)) {
    output_nm_ = 0.0;
    return;
  }
  output_nm_ = std::clamp(torque_nm, 0.0, params_.max_torque_nm);
}

}  // namespace ebike::flt
