// Standard modes and the proportional assist, float reference; see ebike/float/laws/standard.hpp.
#include <algorithm>

#include "ebike/float/laws/standard.hpp"

namespace ebike::flt {

namespace law_detail {

namespace {
// A torque-sensor mode assists forward pedal torque only, and never when pedalling backwards.
bool pedal_gate(const Params& p, const Input& in) noexcept {
  return level_on(in.assist_level) && in.cadence_rad_s >= -p.backpedal_cadence_rad_s &&
         in.pedal_torque_nm > 0.0;
}
}  // namespace

double power_assist_nm(const Params& p, const Input& in) noexcept {
  if (!pedal_gate(p, in) || in.cadence_rad_s <= 0.0) return 0.0;
  const double rider_w = in.pedal_torque_nm * in.cadence_rad_s;
  const double motor_w = std::min(p.power_factor[in.assist_level] * rider_w, p.rated_power_w);
  // Hub motor: ω_wheel = v / R_w, bounded below so that starting from rest stays finite.
  const double wheel_rad_s = std::max(in.wheel_speed_mps, p.power_min_speed_mps) / p.wheel_radius_m;
  return motor_w / wheel_rad_s;
}

double torque_assist_nm(const Params& p, const Input& in) noexcept {
  if (!pedal_gate(p, in)) return 0.0;
  return (p.torque_factor[in.assist_level] * in.pedal_torque_nm) * p.drivetrain_ratio;
}

double proportional_nm(const Params& p, const Input& in) noexcept {
  if (!pedal_gate(p, in)) return 0.0;
  return (p.proportional_ratio * in.pedal_torque_nm) * p.drivetrain_ratio;  // Fan ch. 1
}

double cadence_assist_nm(const Params& p, const Input& in) noexcept {
  if (!level_on(in.assist_level) || in.cadence_rad_s <= p.cadence_threshold_rad_s) return 0.0;
  return p.cadence_torque_fraction[in.assist_level] * p.rated_torque_nm;
}

double emtb_assist_nm(const Params& p, const Input& in) noexcept {
  if (!pedal_gate(p, in)) return 0.0;
  const double gain =
      std::min(p.emtb_sensitivity_per_nm[in.assist_level] * in.pedal_torque_nm, p.emtb_max_gain);
  return (gain * in.pedal_torque_nm) * p.drivetrain_ratio;
}

double walk_assist_nm(const Params& p, const Input& in) noexcept {
  return level_on(in.assist_level) && in.walk ? p.walk_torque_nm : 0.0;
}

}  // namespace law_detail

#define EBIKE_FLT_STEP(Class, expr)                                                          \
  law::AssistCommand<Numerics> Class::step(const law::AssistInput<Numerics>& raw) noexcept { \
    const auto in = law_detail::sanitize(raw);                                               \
    return out_.finish(expr, in.dt_s);                                                       \
  }

EBIKE_FLT_STEP(Proportional, law_detail::proportional_nm(params_, in))
EBIKE_FLT_STEP(PowerAssist, law_detail::power_assist_nm(params_, in))
EBIKE_FLT_STEP(TorqueAssist, law_detail::torque_assist_nm(params_, in))
EBIKE_FLT_STEP(CadenceAssist, law_detail::cadence_assist_nm(params_, in))
EBIKE_FLT_STEP(EmtbAssist, law_detail::emtb_assist_nm(params_, in))
EBIKE_FLT_STEP(HybridAssist, std::max(law_detail::power_assist_nm(params_, in),
                                      law_detail::torque_assist_nm(params_, in)))
EBIKE_FLT_STEP(WalkAssist, law_detail::walk_assist_nm(params_, in))

#undef EBIKE_FLT_STEP

}  // namespace ebike::flt
