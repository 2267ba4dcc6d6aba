// Chen et al. LMI velocity controller, float reference; see ebike/float/laws/chen.hpp.
#include "ebike/float/laws/chen.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::flt {

using chen_detail::kCommandLimitMps;
using chen_detail::kIntegralLimitNm;
using chen_detail::kSpeedLimitMps;
using chen_detail::kStepLimitM;
using law_detail::clamp_output;
using law_detail::level_on;
using law_detail::sanitize;

namespace {
bool assisting(const law::AssistInput<Numerics>& in) noexcept {
  return level_on(in.assist_level) && !in.brake && !in.walk;
}
double law_speed(double speed_mps) noexcept {
  return std::clamp(speed_mps, -kSpeedLimitMps, kSpeedLimitMps);
}
}  // namespace

ChenLmi::ChenLmi(const law::AssistParams<Numerics>& params) noexcept
    : k_speed_(params.chen_gain_speed_nm_s_per_m),
      k_integral_(params.chen_gain_integral_nm_per_m),
      wind_(params.chen_wind_nm_s2_per_m2),
      rolling_nm_(params.chen_rolling_torque_nm),
      rate_per_s_(params.chen_command_rate_per_s),
      rated_nm_(params.rated_torque_nm),
      integral_limit_nm_(std::clamp(params.rated_torque_nm, 0.0, kIntegralLimitNm)),
      target_mps_(params.chen_target_speed_mps),
      out_(params) {}

double ChenLmi::equilibrium_torque_nm(double speed_mps) const noexcept {
  // Chen eq (10), the wind term signed with the motion (it pushes a bike rolling backwards).
  return (wind_ * speed_mps) * std::abs(speed_mps) + rolling_nm_;
}

void ChenLmi::engage(double speed_mps) noexcept {
  // The command starts at the measured speed: engaging does not ask for a speed step.
  engaged_ = true;
  v_d_mps_ = std::clamp(speed_mps, 0.0, kCommandLimitMps);
  integral_nm_ = 0.0;
}

law::AssistCommand<Numerics> ChenLmi::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = sanitize(raw);
  if (!assisting(in)) {
    engaged_ = false;
    integral_nm_ = 0.0;
    deviation_nm_ = 0.0;
    return out_.finish(0.0, in.dt_s);
  }
  const double v = law_speed(in.wheel_speed_mps);
  if (!engaged_) engage(v);

  // Accelerator → v_d (Chen sec. 4.2), low-passed: v_d += w (target − v_d), w = rate·dt.
  const double target = std::clamp(target_mps_[in.assist_level], 0.0, kCommandLimitMps);
  const double w = std::clamp(rate_per_s_ * in.dt_s, 0.0, 1.0);
  v_d_mps_ += w * (target - v_d_mps_);

  // Chen eqs (11), (13), (31): τ_b = τ_b,e(v) + k1 (v − v_d) + k2 ∫(v_d − v).
  const double x1 = v - v_d_mps_;
  const double pre_nm = equilibrium_torque_nm(v) + k_speed_ * x1;
  const double step_m = std::clamp(-x1 * in.dt_s, -kStepLimitM, kStepLimitM);
  const double increment_nm = k_integral_ * step_m;
  // Anti-windup: integrate only up to the value that saturates the output (at 0 or rated).
  const double lo = std::min(integral_nm_, -pre_nm);
  const double hi = std::max(integral_nm_, rated_nm_ - pre_nm);
  integral_nm_ = std::clamp(std::clamp(integral_nm_ + increment_nm, lo, hi), -integral_limit_nm_,
                            integral_limit_nm_);
  deviation_nm_ = k_speed_ * x1 + integral_nm_;
  return out_.finish(pre_nm + integral_nm_, in.dt_s);
}

void ChenLmi::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  out_.start_handover(seed);
  const auto last = sanitize(seed.last_input);
  if (!assisting(last)) {
    engaged_ = false;
    integral_nm_ = 0.0;
    deviation_nm_ = 0.0;
    return;
  }
  // Bumpless: the integral is seeded so that the law's own output equals the last command.
  const double v = law_speed(last.wheel_speed_mps);
  engage(v);
  const double command_nm = clamp_output(seed.last_command.motor_torque_nm, rated_nm_);
  const double pre_nm = equilibrium_torque_nm(v) + k_speed_ * (v - v_d_mps_);
  integral_nm_ = std::clamp(command_nm - pre_nm, -integral_limit_nm_, integral_limit_nm_);
  deviation_nm_ = k_speed_ * (v - v_d_mps_) + integral_nm_;
}

}  // namespace ebike::flt
