// The standard modes of the open firmwares (TSDZ2 OSF, bbs-fw, VESC PAS) and the commercial
// proportional assist of Fan ch. 1, fixed-point twins of ebike/float/laws/standard.hpp.
//
// Conventions
// - Torques in N·m: pedal torque at the crank, motor torque at the motor output (the wheel
//   for a hub motor); drivetrain_ratio is the wheel torque per crank torque of the rider.
// - Power in W, cadence in rad/s, wheel speed in m/s, positive forward.
// - Level 0 (and any level above kMaxAssistLevel) is off; per-level tables in the params.
// - Output clamped to [0, rated_torque_nm]; speed fade, slew, brake and the 6 km/h walk cap
//   are the safety limiter's, not the laws'.
// - Rate: stateless apart from the hand-over blend; one step per control tick.
// - Formats: Torque / Ratio / AngularSpeed / Speed Q8_23, Power Q16_15, Length Q16_15; every
//   product mul<Out> and quotient div<Out> names its format. No floating point.
// - Same algorithms, step by step, as the float references in ebike/float/laws/standard.hpp.
#pragma once

#include <string_view>

#include "ebike/fixed/laws/common.hpp"

namespace ebike::fixed {

namespace law_detail {
// The per-mode torque before clamping, shared by the single modes and the hybrid.
Numerics::Torque power_assist_nm(const Params& p, const Input& in) noexcept;
Numerics::Torque torque_assist_nm(const Params& p, const Input& in) noexcept;
}  // namespace law_detail

// Defines a stateless law class: constructor, step and reset around one torque function.
#define EBIKE_FIXED_STATELESS_LAW(Class, law_name)                                            \
  class Class {                                                                               \
   public:                                                                                    \
    using numerics = Numerics;                                                                \
    static constexpr std::string_view name = law_name;                                        \
    explicit Class(const law::AssistParams<Numerics>& params) noexcept                        \
        : params_(params), out_(params) {}                                                    \
    law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;         \
    void reset(const law::AssistSeed<Numerics>& seed) noexcept { out_.start_handover(seed); } \
                                                                                              \
   private:                                                                                   \
    law::AssistParams<Numerics> params_;                                                      \
    law_detail::Output out_;                                                                  \
  };                                                                                          \
  static_assert(law::AssistLaw<Class>)

// Fan ch. 1: commercial proportional assist, motor torque at the wheel = ratio × the rider's
// torque at the wheel (equal power at a common wheel speed); 1:1 by default.
EBIKE_FIXED_STATELESS_LAW(Proportional, "proportional");
// Power assist (OSF "power" mode): P_motor = factor[level] × P_rider, P_rider = T_pdl × cadence,
// capped at the rated power; a hub motor gives T_M = P_motor / ω_wheel, ω_wheel = v / R_w
// with v bounded below by power_min_speed_mps.
EBIKE_FIXED_STATELESS_LAW(PowerAssist, "power");
// Torque assist (OSF "torque" mode): T_M = factor[level] × T_pdl × drivetrain_ratio.
EBIKE_FIXED_STATELESS_LAW(TorqueAssist, "torque");
// Cadence assist (bbs-fw PAS): fraction[level] × rated torque while cadence > threshold.
EBIKE_FIXED_STATELESS_LAW(CadenceAssist, "cadence");
// eMTB (OSF eMTB mode): progressive, gain = min(sensitivity[level] × T_pdl, emtb_max_gain),
// T_M = gain × T_pdl × drivetrain_ratio (quadratic in T_pdl until the gain bound).
EBIKE_FIXED_STATELESS_LAW(EmtbAssist, "emtb");
// Hybrid (OSF hybrid mode): the larger of power assist and torque assist.
EBIKE_FIXED_STATELESS_LAW(HybridAssist, "hybrid");
// Walk assist: walk_torque_nm while the walk button is held (the limiter caps 6 km/h).
EBIKE_FIXED_STATELESS_LAW(WalkAssist, "walk");

#undef EBIKE_FIXED_STATELESS_LAW

}  // namespace ebike::fixed
