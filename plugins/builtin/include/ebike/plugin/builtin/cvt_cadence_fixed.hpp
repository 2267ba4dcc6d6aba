// The fixed-point half of the built-in CVT strategy "cvt_cadence" (ebike/plugin/builtin/
// cvt_cadence.hpp): the instance that runs the fixed cadence / support law
// (ebike/fixed/cvt/control.hpp) with the rider's controls on raw Q words, and follows the
// tick period of its input. Its fixed path (reset_cvt_q, step_cvt_q and what they call) is
// plugins/builtin/cvt_cadence_fixed.cpp, a translation unit without floating point that
// codegen_checks/ cross-builds for aarch64 with -mgeneral-regs-only (docs/codegen.md).
//
// Conventions
// - No floating point in this header or in what it includes.
// - Split (docs/plugins.md, "The fixed path of a plugin"): the destructor is the class's key
//   function and is defined in cvt_cadence.cpp, so the vtable and the deleting destructor
//   (operator delete) are emitted there, never in the fixed object; the constructor takes every
//   constant already in its Q format (host-side create()).
// - Tick period: the law's per-tick constants (rate-limiter steps, filter gains) are derived
//   for one dt. An input dt_s that is acceptable (kMinTickQ0_31 <= dt <= kMaxTickQ0_31 and
//   dt <= the rider-torque filter's tau, so that its gain dt / tau stays <= 1) and differs from
//   the one they were derived for by more than 1/kTickToleranceInverse re-derives them from the
//   per-second rates and re-engages the law bumplessly from the current Estimate (reset); any
//   other dt (0, negative, saturated, absurd) is refused: reset and step return
//   kUnsupportedTick, a fault for the host (its containment takes over), because the host
//   passes its nominal period and a refused one would otherwise run the law at the wrong rate
//   for good. No allocation: the law is a value, rebuilt in place. At the nominal dt the host-converted constants are used as they
//   are, bit for bit.
// - Q formats: rates in rad/s^2 Q12_19 (|rate| <= 2000 rad/s^2 within the parameter ranges),
//   1 / tau Q8_23 (<= 200 per s); the derived steps in the law's formats (CrankState Q6_25,
//   MotorSpeed Q12_19, gains Q1_30).
#pragma once

#include <array>
#include <cstdint>

#include "ebike/fixed/cvt/control.hpp"
#include "ebike/fixed/cvt/signals.hpp"
#include "ebike/fixed/q.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/plugin/cxx.hpp"

namespace ebike::builtin::cvt_cadence {

inline constexpr std::uint8_t kMaxLevel = 5;
inline constexpr std::uint8_t kNominalLevel = 3;  // scale 1: the seed's f_s

// Accepted tick periods, 100 us (10 kHz) .. 10 ms (100 Hz), as Q0_31 words (round(dt 2^31)).
inline constexpr std::int32_t kMinTickQ0_31 = 214748;
inline constexpr std::int32_t kMaxTickQ0_31 = 21474836;
// A dt within 1/1024 of the one the constants were derived for keeps them (jitter of a
// measured period must not re-engage the law every tick; the rates are then off by < 0.1 %).
inline constexpr std::int64_t kTickToleranceInverse = 1024;
// The callbacks' return code for a tick period the law cannot run at (non-zero = a fault for
// the host; 1 and 2 are the SDK's, ebike/plugin/cxx.hpp).
inline constexpr int kUnsupportedTick = 3;

[[nodiscard]] constexpr std::uint8_t bounded_level(std::uint8_t level) noexcept {
  return level > kMaxLevel ? kMaxLevel : level;
}

// The law's rates per second, for re-deriving its per-tick constants at another dt.
struct FixedRates {
  fixed::cvt::Q12_19 rise_rad_s2{};      // (dw/dt)max = omega_opt C_v(v_fix) / build_up_time
  fixed::cvt::Q12_19 fall_rad_s2{};      // (dw/dt)min = omega_opt / stop_time
  fixed::cvt::Q12_19 fallback_rad_s2{};  // step-through fallback ramp of the MG1 target
  fixed::Q8_23 inv_stop_tau{};           // 1 / stop_filter_tau_s
};

class FixedInstance final : public plugin::Instance {
 public:
  using Scale = std::array<fixed::Q1_30, kMaxLevel + 1>;

  FixedInstance(const fixed::cvt::CadenceControlParams& nominal, fixed::cvt::Duration nominal_dt,
                const FixedRates& rates, fixed::cvt::Torque mg2_cap, const Scale& scale) noexcept
      : nominal_(nominal),
        nominal_dt_(nominal_dt),
        derived_dt_(nominal_dt),
        rates_(rates),
        law_(nominal),
        mg2_cap_(mg2_cap),
        scale_(scale) {}
  // Key function (first non-inline virtual): defined in cvt_cadence.cpp.
  ~FixedInstance() override;
  FixedInstance(const FixedInstance&) = delete;
  FixedInstance& operator=(const FixedInstance&) = delete;

  int reset_cvt_q(const ebike_cvt_seed_q& seed) noexcept override;
  int step_cvt_q(const ebike_cvt_input_q& in, ebike_cvt_output_q& out) noexcept override;

 private:
  // True (and the law rebuilt for dt) when dt is acceptable and differs from derived_dt_.
  bool follow_tick(fixed::cvt::Duration dt) noexcept;

  fixed::cvt::CadenceControlParams nominal_;  // derived for nominal_dt_ (host-side)
  fixed::cvt::Duration nominal_dt_;
  fixed::cvt::Duration derived_dt_;  // the dt law_'s constants are derived for
  FixedRates rates_;
  fixed::cvt::CadenceController law_;
  fixed::cvt::Torque mg2_cap_;
  Scale scale_;
};

}  // namespace ebike::builtin::cvt_cadence
