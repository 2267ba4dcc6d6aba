// The fixed path of the built-in CVT strategy "cvt_cadence": the fixed cadence / support law
// with the rider's assist level and brake applied to the MG2 support, following the tick
// period of its input (conventions: ebike/plugin/builtin/cvt_cadence_fixed.hpp). No floating
// point: cross-built for aarch64 with -mgeneral-regs-only and its object checked for heap /
// soft-float / libm references (codegen_checks/, docs/codegen.md). The rest of the plugin is
// plugins/builtin/cvt_cadence.cpp.
#include "ebike/plugin/builtin/cvt_cadence_fixed.hpp"

#include <cstdint>

#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/q.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/plugin/cxx.hpp"
#include "ebike/pluginhost/abi_convert_q.hpp"

namespace ebike::builtin::cvt_cadence {

namespace fc = fixed::cvt;

namespace {

bool acceptable(fc::Duration dt, fixed::Q8_23 inv_torque_tau) noexcept {
  if (dt.raw() < kMinTickQ0_31 || dt.raw() > kMaxTickQ0_31) return false;
  // The rider-torque rate filter's gain dt / tau must stay <= 1 (a larger one overshoots, and
  // the float twin does not clamp it). dt <= 10 ms and 1/tau <= 200 keep it < 2: no saturation.
  return fixed::mul<fc::Fraction>(dt, inv_torque_tau) <= fc::Fraction::one();
}

// |a - b| > b / kTickToleranceInverse, in 64-bit words (both are positive Q0_31).
bool differs(fc::Duration a, fc::Duration b) noexcept {
  const std::int64_t d = std::int64_t{a.raw()} - std::int64_t{b.raw()};
  const std::int64_t magnitude = d < 0 ? -d : d;
  return magnitude * kTickToleranceInverse > std::int64_t{b.raw()};
}

}  // namespace

bool FixedInstance::follow_tick(fc::Duration dt) noexcept {
  if (!acceptable(dt, nominal_.inv_tau) || !differs(dt, derived_dt_)) return false;
  fc::CadenceControlParams p = nominal_;
  if (dt.raw() != nominal_dt_.raw()) {
    // The float law's constructor (core_float/src/cvt_control.cpp) with dt: steps = rate x dt,
    // gains = dt / tau; the stop filter's gain clamped to (0, 1] as detail::stop_filter_alpha.
    p.rise_step = fixed::mul<fc::CrankState>(rates_.rise_rad_s2, dt);
    p.fall_step = fixed::mul<fc::CrankState>(rates_.fall_rad_s2, dt);
    p.fallback_step = fixed::mul<fc::MotorSpeed>(rates_.fallback_rad_s2, dt);
    p.filter_alpha = fixed::mul<fc::Fraction>(dt, nominal_.inv_tau);
    const fc::Fraction stop = fixed::mul<fc::Fraction>(dt, rates_.inv_stop_tau);
    p.stop_alpha =
        stop > fc::Fraction::zero() && stop < fc::Fraction::one() ? stop : fc::Fraction::one();
  }
  law_ = fc::CadenceController(p);
  derived_dt_ = dt;
  return true;
}

int FixedInstance::reset_cvt_q(const ebike_cvt_seed_q& seed) noexcept {
  const pluginhost::CvtInputFixed last = pluginhost::abi::from_c(seed.last_input);
  if (!acceptable(last.dt_s, nominal_.inv_tau)) return kUnsupportedTick;
  follow_tick(last.dt_s);
  law_.reset(last.estimate);
  return plugin::kOk;
}

int FixedInstance::step_cvt_q(const ebike_cvt_input_q& in, ebike_cvt_output_q& out) noexcept {
  const pluginhost::CvtInputFixed x = pluginhost::abi::from_c(in);
  if (!acceptable(x.dt_s, nominal_.inv_tau)) {
    out = pluginhost::abi::to_c(fc::Command{});
    return kUnsupportedTick;
  }
  // A new tick period re-engages the law from this Estimate (bumpless, as a strategy swap).
  if (follow_tick(x.dt_s)) law_.reset(x.estimate);
  fc::Command c = law_.step(x.estimate);
  fc::Torque mg2{};
  if (!x.brake) {
    // Q8_23 x Q1_30 into Q8_23: exact at level 3 (scale 2^30), saturating at +-256 N·m only
    // where the cap below clamps anyway.
    mg2 = fixed::mul<fc::Torque>(c.mg2_torque_target_nm, scale_[bounded_level(x.assist_level)]);
  }
  c.mg2_torque_target_nm = fixed::clamp(mg2, -mg2_cap_, mg2_cap_);
  out = pluginhost::abi::to_c(c);
  return plugin::kOk;
}

}  // namespace ebike::builtin::cvt_cadence
