// The safety limiter of the fixed-point core: the float limiter (ebike/float/safety_limiter.hpp)
// step by step in Q formats. No floating point: parameters arrive as Q values (converted on
// the host by ebike/fixed/host/limiter_convert.hpp, or the consteval defaults of
// LimiterParams); no heap, no exceptions, no I/O.
//
// Conventions
// - Q formats (ebike/fixed/numerics.hpp): torque, rates (N·m/s), speeds, cadence Q8_23;
//   dt and the cut-off ramp time Q0_31; power Q16_15; wheel radius and cut-off distance
//   Q16_15 in the parameters. Internally the distance since pedalling stopped is a Q8_23
//   accumulator (LSB 1.2e-7 m; a Q16_15 sum would drift by up to 0.5 LSB = 1.5e-5 m per tick),
//   saturating at 256 m, and max_power × wheel_radius is a Q16_15 product.
// - Divisions (fade, cut-off ramp step, power envelope) are one 64-bit integer product and
//   quotient, rounded to nearest (ties away from zero) and saturated: ≤ 0.5 LSB of the result.
// - Plausibility: fixed values cannot be NaN; an input saturated at its Q range is outside the
//   plausibility ranges of LimiterParams (which sit well inside the Q ranges), so it is
//   implausible and latches a hazardous fault like a NaN does in the float core.
// - Signs, rate and the order of rules in step(): as in the float limiter.
#pragma once

#include "ebike/fixed/numerics.hpp"
#include "ebike/fixed/q.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/law/safety.hpp"

namespace ebike::fixed {

class SafetyLimiter {
 public:
  using Params = law::LimiterParams<Numerics>;
  using Output = law::LimitedCommand<Numerics>;
  using Torque = Numerics::Torque;
  using Distance = Q8_23;  // internal distance accumulator, m

  explicit SafetyLimiter(const Params& params) noexcept;

  Output step(const law::AssistInput<Numerics>& in,
              law::AssistCommand<Numerics> requested) noexcept;

  // Clears a latched hazardous fault (not kBadConfig); output restarts from zero.
  void rider_reset() noexcept;

  // Bumpless hand-over from the last output; clamped to [0, max_torque_nm].
  void seed(Torque torque_nm) noexcept;

  [[nodiscard]] bool latched() const noexcept { return latched_ || config_fault_; }
  [[nodiscard]] law::SafetyFault latched_faults() const noexcept { return latched_faults_; }
  [[nodiscard]] bool config_fault() const noexcept { return config_fault_; }
  [[nodiscard]] Torque output_nm() const noexcept { return output_nm_; }
  [[nodiscard]] Distance distance_since_stop_m() const noexcept { return distance_since_stop_m_; }
  [[nodiscard]] Numerics::Speed speed_limit_mps() const noexcept { return speed_limit_mps_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  [[nodiscard]] law::SafetyFault validate(const law::AssistInput<Numerics>& in,
                                          law::AssistCommand<Numerics> requested) const noexcept;
  [[nodiscard]] bool is_pedalling(const law::AssistInput<Numerics>& in) const noexcept;

  Params params_;
  Numerics::Speed speed_limit_mps_{};
  Q16_15 power_radius_wm_{};  // max_power_w × wheel_radius_m
  Distance cutoff_distance_m_{};
  bool config_fault_ = false;
  bool latched_ = false;
  law::SafetyFault latched_faults_ = law::SafetyFault::kNone;
  Torque output_nm_{};
  Distance distance_since_stop_m_ = Distance::max();
};

}  // namespace ebike::fixed
