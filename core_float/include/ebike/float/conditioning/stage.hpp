// Input conditioning of the float core (issue 4): raw torque ADC counts, PAS edges, Hall
// sectors or encoder counts → a law::AssistInput, the fault word and the assist scale.
// The fixed twin (ebike/fixed/conditioning/stage.hpp) is the same algorithm step by step;
// the integer state machines both use are in ebike/law/conditioning.hpp.
//
// Conventions
// - Units: SI doubles as ebike::flt::Numerics (N·m, rad/s, m/s, s); raw readings and time
//   are integers (counts, µs), see ebike/law/conditioning.hpp.
// - Rate: step() once per control tick, dt from the raw input (1 ms at 1 kHz).
// - Order in ConditioningStage::step: wheel → PAS → torque → wheel-loss → faults → output.
//   Each piece reads the others' state of this tick as produced earlier in that order.
// - Zero assist (assist_scale 0) also zeroes pedal torque and cadence in the AssistInput, so
//   the limiter's not-pedalling cut-off ramp takes the motor to zero even if the daemon
//   ignored the scale; limp (0 < scale < 1) is for the daemon to apply to the law's request
//   before the limiter, so that the limiter's slew limits the change (no torque step).
// - No heap, no exceptions, no I/O.
#pragma once

#include <cstdint>

#include "ebike/float/numerics.hpp"
#include "ebike/law/conditioning.hpp"

namespace ebike::flt {

using ConditioningParams = law::ConditioningParams<Numerics>;

// What the torque conditioner needs to know about the crank this tick.
struct CrankState {
  bool trusted = false;         // consistent forward cadence
  bool turn_completed = false;  // a whole forward crank turn ended this tick
};

// Torque sensor: electrical window → median of 3 → zero tracking → calibration table →
// low-pass → saturation, stuck and torque-without-cadence checks.
class TorqueConditioner {
 public:
  explicit TorqueConditioner(const ConditioningParams& params) noexcept;
  // Conditioned crank torque, N·m (≥ 0; zero while calibrating or electrically faulty).
  double step(std::uint16_t counts, std::uint32_t dt_us, const CrankState& crank,
              law::FaultBook& book) noexcept;
  void rider_reset() noexcept;  // re-learns the zero, clears the stuck detector

  // The calibration table alone: counts above the zero in 1/256 count → N·m, clamped to
  // [0, top]. `saturated` is set above the top point.
  [[nodiscard]] double calibrate(std::int32_t above_zero_x256, bool& saturated) const noexcept;
  [[nodiscard]] const law::ZeroTracker& zero() const noexcept { return zero_; }
  [[nodiscard]] double filtered_nm() const noexcept { return filtered_nm_; }

 private:
  ConditioningParams params_;
  law::ZeroTracker::Config zero_config_{};
  law::Debounced open_;
  law::Debounced short_;
  law::Debounced saturated_;
  law::Median3 median_;
  law::ZeroTracker zero_;
  law::HoldTimer no_cadence_;
  std::int32_t last_valid_counts_ = 0;
  bool have_valid_ = false;
  double filtered_nm_ = 0.0;
  double turn_min_nm_ = 0.0;
  double turn_max_nm_ = 0.0;
  bool turn_started_ = false;
  std::uint8_t flat_turns_ = 0;
  std::uint32_t since_push_us_ = 1000000u;
};

// Cadence and crank angle from the PAS quadrature counter.
class CadenceConditioner {
 public:
  explicit CadenceConditioner(const ConditioningParams& params) noexcept;
  void step(std::int32_t edge_count, std::uint32_t dt_us, double wheel_speed_mps,
            law::FaultBook& book) noexcept;
  void rider_reset() noexcept {}

  [[nodiscard]] double cadence_rad_s() const noexcept { return cadence_rad_s_; }
  // Crank angle from the net edge count since power-up, [0, 2π): 0 is the edge-cell
  // boundary at power-on (no absolute reference without an index sensor), interpolated
  // between edges while the cadence is trusted (crank_interpolate). Error bounds in
  // docs/conditioning.md: without interpolation it lags by [0, 1 edge); with it, at a steady
  // cadence ω, by at most 2·ω·dt (edge time-stamps and period quantised to the tick), and
  // never by a whole edge.
  [[nodiscard]] double crank_angle_rad() const noexcept;
  [[nodiscard]] CrankState crank() const noexcept {
    return {pas_.trusted(config_), pas_.turn_completed()};
  }
  [[nodiscard]] const law::PasTracker& tracker() const noexcept { return pas_; }
  // The stop timeout for a wheel speed: the time to roll pas_stop_distance_m, µs.
  [[nodiscard]] std::uint32_t speed_cap_us(double wheel_speed_mps) const noexcept;

 private:
  ConditioningParams params_;
  law::PasTracker::Config config_{};
  law::PasTracker pas_;
  law::Debounced vibration_;
  law::Debounced backpedal_;
  double cadence_rad_s_ = 0.0;
};

// Wheel speed from Hall sectors (Ho eq 19 over a whole electrical turn) or an encoder.
class WheelSpeedConditioner {
 public:
  explicit WheelSpeedConditioner(const ConditioningParams& params) noexcept;
  void step(const law::RawSensorInput& raw, law::FaultBook& book) noexcept;
  // Speed loss while the rider pushes and pedals (TSDZ2 OSF E08): limp mode.
  void check_loss(double pedal_torque_nm, bool cadence_trusted, std::uint32_t dt_us,
                  law::FaultBook& book) noexcept;

  [[nodiscard]] double speed_mps() const noexcept { return speed_mps_; }
  [[nodiscard]] std::uint32_t rejected() const noexcept { return rejected_total_; }

 private:
  [[nodiscard]] double rate_mps(std::uint32_t edges, std::uint32_t time_us) const noexcept;

  ConditioningParams params_;
  double circumference_m_ = 0.0;
  law::WheelEdgeDecoder decoder_;
  law::EdgeTracker tracker_;
  std::uint32_t now_us_ = 0;
  std::uint32_t last_eval_us_ = 0;
  double speed_mps_ = 0.0;
  bool fresh_ = true;
  std::uint8_t rejects_ = 0;
  std::uint32_t rejected_total_ = 0;
  law::Debounced implausible_;
  law::Debounced hall_invalid_;
  law::HoldTimer lost_set_;
  law::HoldTimer lost_clear_;
  std::uint32_t since_push_us_ = 1000000u;
};

class ConditioningStage {
 public:
  using Output = law::ConditionedInput<Numerics>;
  // Invalid parameters: permanent kBadConfig, assist scale 0.
  explicit ConditioningStage(const ConditioningParams& params) noexcept;
  Output step(const law::RawSensorInput& raw) noexcept;
  // The rider's explicit reset: clears latches, re-learns the torque zero.
  void rider_reset() noexcept;

  [[nodiscard]] const law::FaultBook& faults() const noexcept { return book_; }
  [[nodiscard]] const TorqueConditioner& torque() const noexcept { return torque_; }
  [[nodiscard]] const CadenceConditioner& cadence() const noexcept { return cadence_; }
  [[nodiscard]] const WheelSpeedConditioner& wheel() const noexcept { return wheel_; }
  [[nodiscard]] bool config_ok() const noexcept { return config_ok_; }

 private:
  ConditioningParams params_;
  bool config_ok_ = false;
  law::FaultBook book_;
  TorqueConditioner torque_;
  CadenceConditioner cadence_;
  WheelSpeedConditioner wheel_;
};

[[nodiscard]] bool conditioning_params_valid(const ConditioningParams& p) noexcept;

}  // namespace ebike::flt
