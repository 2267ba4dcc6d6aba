// Chen et al.'s multi-objective LMI velocity controller (seed 001), fixed-point twin of
// ebike/float/laws/chen.hpp: the same algorithm step by step.
//
// Conventions
// - Torque Q8_23 N·m at the wheel, speed Q8_23 m/s, dt Q0_31 s, gains Q8_23 (N·m per m/s,
//   N·m per m, N·m per (m/s)²). Positive forward.
// - Internal formats, chosen so that the state does not lose resolution per tick:
//   v_d Q4_27 (±16 m/s, LSB 7.5e-9 m/s; the command is bounded to [0, 15] m/s), the
//   low-pass weight rate·dt Q1_30, the integral torque k2·∫(v_d − v) Q6_25 (±64 N·m,
//   LSB 3.0e-8 N·m; bounded to min(rated, 60) N·m), the per-tick step (v_d − v)·dt Q2_29
//   (±4 m, LSB 1.9e-9 m).
// - Every product names its format (mul<Out>) and rounds once to nearest (<= 0.5 LSB).
// - Law, mapping, anti-windup, ranges, gating and hand-over: see the float twin.
// - Rate: one step per control tick. No floating point anywhere.
#pragma once

#include <string_view>

#include "ebike/fixed/laws/common.hpp"

namespace ebike::fixed {

namespace chen_detail {
using CommandSpeed = Q<4, 27>;
using IntegralTorque = Q<6, 25>;
using StepLength = Q2_29;
inline constexpr Numerics::Speed kSpeedLimitMps{32.0L};
inline constexpr CommandSpeed kCommandLimitMps{15.0L};
inline constexpr IntegralTorque kIntegralLimitNm{60.0L};
}  // namespace chen_detail

class ChenLmi {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "lmi";

  explicit ChenLmi(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

  [[nodiscard]] chen_detail::CommandSpeed command_speed_mps() const noexcept { return v_d_mps_; }
  [[nodiscard]] chen_detail::IntegralTorque integral_nm() const noexcept { return integral_nm_; }
  [[nodiscard]] Numerics::Torque deviation_torque_nm() const noexcept { return deviation_nm_; }
  [[nodiscard]] Numerics::Torque equilibrium_torque_nm(Numerics::Speed speed_mps) const noexcept;

 private:
  void engage(Numerics::Speed speed_mps) noexcept;

  Numerics::Ratio k_speed_;
  Numerics::Ratio k_integral_;
  Numerics::Ratio wind_;
  Numerics::Torque rolling_nm_;
  Numerics::Ratio rate_per_s_;
  Numerics::Torque rated_nm_;
  chen_detail::IntegralTorque integral_limit_nm_;
  std::array<Numerics::Speed, law::kAssistLevels> target_mps_;
  bool engaged_ = false;
  chen_detail::CommandSpeed v_d_mps_{};
  chen_detail::IntegralTorque integral_nm_{};
  Numerics::Torque deviation_nm_{};
  law_detail::Output out_;
};
static_assert(law::AssistLaw<ChenLmi>);

}  // namespace ebike::fixed
