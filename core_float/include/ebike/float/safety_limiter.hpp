// The safety limiter of the float core: every law's command passes it before the motor.
// It enforces the EN 15194 power-management rules whatever the law asks (docs/safety.md).
//
// Conventions
// - Units: SI doubles (N·m, m/s, rad/s, s, W, m), as ebike::flt::Numerics.
// - Signs: output torque is in [0, max_torque_nm]; positive drives forward.
// - Rate: step() once per control tick with the tick in in.dt_s (1 ms at 1 kHz).
// - Order of rules in step(), the same in the fixed core: validate → latch → distance since
//   pedalling stopped → brake → mode (walk / assist / cut-off) → slew → envelope (rated
//   torque, speed fade, power) → output.
// - Invalid inputs are detected with std::isfinite and the plausibility ranges of
//   LimiterParams; they latch a hazardous fault (zero torque) until rider_reset().
// - No heap, no exceptions, no I/O.
#pragma once

#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/law/safety.hpp"

namespace ebike::flt {

class SafetyLimiter {
 public:
  using Params = law::LimiterParams<Numerics>;
  using Output = law::LimitedCommand<Numerics>;

  // Invalid parameters (non-finite, non-positive limits, walk cap above 6 km/h, cut-off
  // distance above 2 m, unknown profile) put the limiter in a permanent kBadConfig state.
  explicit SafetyLimiter(const Params& params) noexcept;

  Output step(const law::AssistInput<Numerics>& in,
              law::AssistCommand<Numerics> requested) noexcept;

  // Explicit rider action (e.g. power cycle or a long button press) that clears a latched
  // hazardous fault. The output restarts from zero and assist needs pedalling again.
  // Does not clear kBadConfig.
  void rider_reset() noexcept;

  // Bumpless hand-over: the slew limiter continues from this torque (the last output that
  // reached the motor). Clamped to [0, max_torque_nm]; a non-finite torque seeds zero.
  void seed(double torque_nm) noexcept;

  [[nodiscard]] bool latched() const noexcept { return latched_ || config_fault_; }
  [[nodiscard]] law::SafetyFault latched_faults() const noexcept { return latched_faults_; }
  [[nodiscard]] bool config_fault() const noexcept { return config_fault_; }
  [[nodiscard]] double output_nm() const noexcept { return output_nm_; }
  [[nodiscard]] double distance_since_stop_m() const noexcept { return distance_since_stop_m_; }
  [[nodiscard]] double speed_limit_mps() const noexcept { return speed_limit_mps_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  [[nodiscard]] law::SafetyFault validate(const law::AssistInput<Numerics>& in,
                                          law::AssistCommand<Numerics> requested) const noexcept;
  [[nodiscard]] bool is_pedalling(const law::AssistInput<Numerics>& in) const noexcept;

  Params params_;
  double speed_limit_mps_ = 0.0;
  double power_radius_wm_ = 0.0;  // max_power_w × wheel_radius_m: torque limit × speed
  bool config_fault_ = false;
  bool latched_ = false;
  law::SafetyFault latched_faults_ = law::SafetyFault::kNone;
  double output_nm_ = 0.0;
  double distance_since_stop_m_ = 0.0;
};

}  // namespace ebike::flt
