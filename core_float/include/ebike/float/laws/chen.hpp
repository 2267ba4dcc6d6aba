// Chen et al.'s multi-objective LMI velocity controller (seed 001), float reference.
//
// Conventions
// - SI: speed m/s, torque N·m at the wheel (hub motor), time s. Positive forward.
// - Law: τ_b = τ_b,e(v) + τ_b,c (Chen eq 11) with the equilibrium torque of eq (10),
//   τ_b,e = c_w·v·|v| + τ_r,0, and the deviation torque of the state feedback u = k·x,
//   x = (v − v_d, ∫(v_d − v) dt) (Chen sec. 3.1, eq 31: k = [−1.9495, 0.1518]).
//   The integral is held as the torque k2·∫(v_d − v) (so that a hand-over can seed it
//   without a division).
// - Accelerator → v_d: the AssistInput has no throttle; the assist level is the accelerator
//   angle, v_d = chen_target_speed_mps[level] (Chen sec. 4.2: v_d = φ v_max / φ_max), passed
//   through a first-order low-pass at chen_command_rate_per_s (the seed's "low-passed step").
// - Anti-windup: the integral never moves beyond the value that puts the output at 0 or at
//   rated_torque_nm (it may stay beyond if it already was), and |integral| <= min(rated, 60 N·m).
// - Ranges (shared with the fixed twin's formats): speed used by the law |v| <= 32 m/s,
//   v_d in [0, 15] m/s, integral increment per tick from (v_d − v)·dt bounded to ±4 m.
// - Level 0, brake or walk: no output, integral cleared; the next engagement starts v_d at
//   the measured speed.
// - Rate: one step per control tick; time enters through dt_s only.
// - The fixed twin (ebike/fixed/laws/chen.hpp) is the same algorithm step by step.
// - docs/chen-lmi.md: the seed's unit mix-ups, the mapping, the derivations.
#pragma once

#include <string_view>

#include "ebike/float/laws/common.hpp"

namespace ebike::flt {

namespace chen_detail {
inline constexpr double kSpeedLimitMps = 32.0;    // the law's speed range (115 km/h)
inline constexpr double kCommandLimitMps = 15.0;  // v_d range (fixed: Q4_27, ±16 m/s)
inline constexpr double kIntegralLimitNm = 60.0;  // fixed: Q6_25, ±64 N·m
inline constexpr double kStepLimitM = 4.0;        // fixed: Q2_29, ±4 m
}  // namespace chen_detail

class ChenLmi {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "lmi";

  explicit ChenLmi(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

  // State, for tests and telemetry.
  [[nodiscard]] double command_speed_mps() const noexcept { return v_d_mps_; }
  [[nodiscard]] double integral_nm() const noexcept { return integral_nm_; }
  // τ_b,c of the last step: the regulated output z_u of Chen eq (13).
  [[nodiscard]] double deviation_torque_nm() const noexcept { return deviation_nm_; }
  // τ_b,e of Chen eq (10) at speed v.
  [[nodiscard]] double equilibrium_torque_nm(double speed_mps) const noexcept;

 private:
  void engage(double speed_mps) noexcept;

  double k_speed_;     // k1
  double k_integral_;  // k2
  double wind_;        // c_w
  double rolling_nm_;  // τ_r,0
  double rate_per_s_;
  double rated_nm_;
  double integral_limit_nm_;
  law::LevelTable<Numerics> target_mps_;
  bool engaged_ = false;
  double v_d_mps_ = 0.0;
  double integral_nm_ = 0.0;
  double deviation_nm_ = 0.0;
  law_detail::Output out_;
};
static_assert(law::AssistLaw<ChenLmi>);

}  // namespace ebike::flt
