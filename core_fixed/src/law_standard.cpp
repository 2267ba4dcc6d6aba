// Standard modes and the proportional assist, fixed point; see ebike/fixed/laws/standard.hpp.
// The same algorithm as core_float/src/law_standard.cpp, step by step. No floating point.
#include "ebike/fixed/laws/standard.hpp"

namespace ebike::fixed {

namespace law_detail {

namespace {
using Power = Numerics::Power;
using Ratio = Numerics::Ratio;
using AngularSpeed = Numerics::AngularSpeed;

bool pedal_gate(const Params& p, const Input& in) noexcept {
  return level_on(in.assist_level) && in.cadence_rad_s >= -p.backpedal_cadence_rad_s &&
         in.pedal_torque_nm > Torque::zero();
}
}  // namespace

Torque power_assist_nm(const Params& p, const Input& in) noexcept {
  if (!pedal_gate(p, in) || in.cadence_rad_s <= AngularSpeed::zero()) return Torque::zero();
  // T × ω ≤ 256 × 256 W: always within Q16_15.
  const Power rider_w = mul<Power>(in.pedal_torque_nm, in.cadence_rad_s);
  const Power motor_w = min(mul<Power>(p.power_factor[in.assist_level], rider_w), p.rated_power_w);
  const AngularSpeed wheel_rad_s =
      div<AngularSpeed>(max(in.wheel_speed_mps, p.power_min_speed_mps), p.wheel_radius_m);
  return div<Torque>(motor_w, wheel_rad_s);
}

Torque torque_assist_nm(const Params& p, const Input& in) noexcept {
  if (!pedal_gate(p, in)) return Torque::zero();
  return mul<Torque>(mul<Torque>(p.torque_factor[in.assist_level], in.pedal_torque_nm),
                     p.drivetrain_ratio);
}

Torque proportional_nm(const Params& p, const Input& in) noexcept {
  if (!pedal_gate(p, in)) return Torque::zero();
  return mul<Torque>(mul<Torque>(p.proportional_ratio, in.pedal_torque_nm),
                     p.drivetrain_ratio);  // Fan ch. 1
}

Torque cadence_assist_nm(const Params& p, const Input& in) noexcept {
  if (!level_on(in.assist_level) || in.cadence_rad_s <= p.cadence_threshold_rad_s)
    return Torque::zero();
  return mul<Torque>(p.cadence_torque_fraction[in.assist_level], p.rated_torque_nm);
}

Torque emtb_assist_nm(const Params& p, const Input& in) noexcept {
  if (!pedal_gate(p, in)) return Torque::zero();
  const Ratio gain = min(mul<Ratio>(p.emtb_sensitivity_per_nm[in.assist_level], in.pedal_torque_nm),
                         p.emtb_max_gain);
  return mul<Torque>(mul<Torque>(gain, in.pedal_torque_nm), p.drivetrain_ratio);
}

Torque walk_assist_nm(const Params& p, const Input& in) noexcept {
  return level_on(in.assist_level) && in.walk ? p.walk_torque_nm : Torque::zero();
}

}  // namespace law_detail

#define EBIKE_FIXED_STEP(Class, expr)                                                        \
  law::AssistCommand<Numerics> Class::step(const law::AssistInput<Numerics>& raw) noexcept { \
    const auto in = law_detail::sanitize(raw);                                               \
    return out_.finish(expr, in.dt_s);                                                       \
  }

EBIKE_FIXED_STEP(Proportional, law_detail::proportional_nm(params_, in))
EBIKE_FIXED_STEP(PowerAssist, law_detail::power_assist_nm(params_, in))
EBIKE_FIXED_STEP(TorqueAssist, law_detail::torque_assist_nm(params_, in))
EBIKE_FIXED_STEP(CadenceAssist, law_detail::cadence_assist_nm(params_, in))
EBIKE_FIXED_STEP(EmtbAssist, law_detail::emtb_assist_nm(params_, in))
EBIKE_FIXED_STEP(HybridAssist, max(law_detail::power_assist_nm(params_, in),
                                   law_detail::torque_assist_nm(params_, in)))
EBIKE_FIXED_STEP(WalkAssist, law_detail::walk_assist_nm(params_, in))

#undef EBIKE_FIXED_STEP

}  // namespace ebike::fixed
