// Chen et al. LMI velocity controller, fixed point; see ebike/fixed/laws/chen.hpp. No floating
// point: the same algorithm as core_float/src/law_chen.cpp, step by step.
#include "ebike/fixed/laws/chen.hpp"

namespace ebike::fixed {

using chen_detail::CommandSpeed;
using chen_detail::IntegralTorque;
using chen_detail::kCommandLimitMps;
using chen_detail::kIntegralLimitNm;
using chen_detail::kSpeedLimitMps;
using chen_detail::StepLength;
using law_detail::clamp_output;
using law_detail::level_on;
using law_detail::sanitize;
using Torque = Numerics::Torque;
using Speed = Numerics::Speed;

namespace {
bool assisting(const law::AssistInput<Numerics>& in) noexcept {
  return level_on(in.assist_level) && !in.brake && !in.walk;
}
Speed law_speed(Speed speed_mps) noexcept {
  return clamp(speed_mps, -kSpeedLimitMps, kSpeedLimitMps);
}
}  // namespace

ChenLmi::ChenLmi(const law::AssistParams<Numerics>& params) noexcept
    : k_speed_(params.chen_gain_speed_nm_s_per_m),
      k_integral_(params.chen_gain_integral_nm_per_m),
      wind_(params.chen_wind_nm_s2_per_m2),
      rolling_nm_(params.chen_rolling_torque_nm),
      rate_per_s_(params.chen_command_rate_per_s),
      rated_nm_(params.rated_torque_nm),
      integral_limit_nm_(clamp(q_cast<IntegralTorque>(params.rated_torque_nm),
                               IntegralTorque::zero(), kIntegralLimitNm)),
      target_mps_(params.chen_target_speed_mps),
      out_(params) {}

Torque ChenLmi::equilibrium_torque_nm(Speed speed_mps) const noexcept {
  // Chen eq (10): c_w·v·|v| + τ_r,0. |c_w·v| <= 0.2·32 and the product <= 205 N·m: no saturation
  // within the catalog's ranges.
  return mul<Torque>(mul<Torque>(wind_, speed_mps), abs(speed_mps)) + rolling_nm_;
}

void ChenLmi::engage(Speed speed_mps) noexcept {
  engaged_ = true;
  v_d_mps_ = clamp(q_cast<CommandSpeed>(speed_mps), CommandSpeed::zero(), kCommandLimitMps);
  integral_nm_ = IntegralTorque::zero();
}

law::AssistCommand<Numerics> ChenLmi::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = sanitize(raw);
  if (!assisting(in)) {
    engaged_ = false;
    integral_nm_ = IntegralTorque::zero();
    deviation_nm_ = Torque::zero();
    return out_.finish(Torque::zero(), in.dt_s);
  }
  const Speed v = law_speed(in.wheel_speed_mps);
  if (!engaged_) engage(v);

  // Accelerator → v_d (Chen sec. 4.2), low-passed: v_d += w (target − v_d), w = rate·dt.
  const CommandSpeed target = clamp(q_cast<CommandSpeed>(target_mps_[in.assist_level]),
                                    CommandSpeed::zero(), kCommandLimitMps);
  const Q1_30 w = clamp(mul<Q1_30>(rate_per_s_, in.dt_s), Q1_30::zero(), Q1_30::one());
  v_d_mps_ = v_d_mps_ + mul<CommandSpeed>(w, target - v_d_mps_);

  // Chen eqs (11), (13), (31): τ_b = τ_b,e(v) + k1 (v − v_d) + k2 ∫(v_d − v).
  const Speed x1 = v - q_cast<Speed>(v_d_mps_);
  const Torque pre_nm = equilibrium_torque_nm(v) + mul<Torque>(k_speed_, x1);
  const StepLength step_m = mul<StepLength>(-x1, in.dt_s);
  const IntegralTorque increment_nm = mul<IntegralTorque>(k_integral_, step_m);
  // Anti-windup: integrate only up to the value that saturates the output (at 0 or rated).
  const IntegralTorque lo = min(integral_nm_, q_cast<IntegralTorque>(-pre_nm));
  const IntegralTorque hi = max(integral_nm_, q_cast<IntegralTorque>(rated_nm_ - pre_nm));
  integral_nm_ =
      clamp(clamp(integral_nm_ + increment_nm, lo, hi), -integral_limit_nm_, integral_limit_nm_);
  const Torque integral = q_cast<Torque>(integral_nm_);
  deviation_nm_ = mul<Torque>(k_speed_, x1) + integral;
  return out_.finish(pre_nm + integral, in.dt_s);
}

void ChenLmi::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  out_.start_handover(seed);
  const auto last = sanitize(seed.last_input);
  if (!assisting(last)) {
    engaged_ = false;
    integral_nm_ = IntegralTorque::zero();
    deviation_nm_ = Torque::zero();
    return;
  }
  const Speed v = law_speed(last.wheel_speed_mps);
  engage(v);
  const Torque command_nm = clamp_output(seed.last_command.motor_torque_nm, rated_nm_);
  const Speed x1 = v - q_cast<Speed>(v_d_mps_);
  const Torque pre_nm = equilibrium_torque_nm(v) + mul<Torque>(k_speed_, x1);
  integral_nm_ =
      clamp(q_cast<IntegralTorque>(command_nm - pre_nm), -integral_limit_nm_, integral_limit_nm_);
  deviation_nm_ = mul<Torque>(k_speed_, x1) + q_cast<Torque>(integral_nm_);
}

}  // namespace ebike::fixed
