// Input conditioning of the fixed-point core (issue 4): the float stage
// (ebike/float/conditioning/stage.hpp) step by step in Q formats. No floating point:
// parameters arrive as Q values (ebike/fixed/host/conditioning_convert.hpp, or the consteval
// defaults of ConditioningParams); no heap, no exceptions, no I/O.
//
// Conventions
// - Q formats (ebike/fixed/numerics.hpp): torque, cadence, speed, accelerations and the assist
//   scale Q8_23; wheel radius and the PAS stop distance Q16_15; dt Q0_31; crank angle a
//   BinaryAngle. Interpolation fractions and the filter gain are Q1_30.
// - Every rate is one 64-bit integer quotient of integer counts and µs, rounded to nearest:
//   ≤ 0.5 LSB of Q8_23 plus the representation of 2π (Q3_28, 1.4e-9 relative) and of the
//   circumference (Q8_23). The error budget is in docs/conditioning.md.
// - The integer state machines (edges, zero, timers, fault book) are the shared ones of
//   ebike/law/conditioning.hpp: the two cores take the same integer decisions on the same raw
//   stream, except where a physical threshold is compared (documented there).
// - Order of steps, signs and rate: as in the float stage.
#pragma once

#include <cstdint>

#include "ebike/fixed/numerics.hpp"
#include "ebike/fixed/q.hpp"
#include "ebike/law/conditioning.hpp"

namespace ebike::fixed {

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
  // Conditioned crank torque, N·m, Q8_23 (≥ 0; zero while calibrating or electrically faulty).
  Q8_23 step(std::uint16_t counts, std::uint32_t dt_us, const CrankState& crank,
             law::FaultBook& book) noexcept;
  void rider_reset() noexcept;  // re-learns the zero, clears the stuck detector

  // The calibration table alone: counts above the zero in 1/256 count → N·m, clamped to
  // [0, top]. `saturated` is set above the top point.
  [[nodiscard]] Q8_23 calibrate(std::int32_t above_zero_x256, bool& saturated) const noexcept;
  [[nodiscard]] const law::ZeroTracker& zero() const noexcept { return zero_; }
  [[nodiscard]] Q8_23 filtered_nm() const noexcept { return filtered_nm_; }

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
  Q8_23 filtered_nm_{};
  Q8_23 turn_min_nm_{};
  Q8_23 turn_max_nm_{};
  bool turn_started_ = false;
  std::uint8_t flat_turns_ = 0;
  std::uint32_t since_push_us_ = 1000000u;
};

// Cadence and crank angle from the PAS quadrature counter.
class CadenceConditioner {
 public:
  explicit CadenceConditioner(const ConditioningParams& params) noexcept;
  void step(std::int32_t edge_count, std::uint32_t dt_us, Q8_23 wheel_speed_mps,
            law::FaultBook& book) noexcept;
  void rider_reset() noexcept {}

  [[nodiscard]] Q8_23 cadence_rad_s() const noexcept { return cadence_rad_s_; }
  // Crank angle from the net edge count since power-up (binary angle): 0 is the edge-cell
  // boundary at power-on (no absolute reference without an index sensor). Error bound in
  // docs/conditioning.md: lags the true angle by less than one edge (3.75° at 96 edges).
  [[nodiscard]] BinaryAngle crank_angle() const noexcept;
  [[nodiscard]] CrankState crank() const noexcept {
    return {pas_.trusted(config_), pas_.turn_completed()};
  }
  [[nodiscard]] const law::PasTracker& tracker() const noexcept { return pas_; }
  // The stop timeout for a wheel speed: the time to roll pas_stop_distance_m, µs.
  [[nodiscard]] std::uint32_t speed_cap_us(Q8_23 wheel_speed_mps) const noexcept;

 private:
  ConditioningParams params_;
  law::PasTracker::Config config_{};
  law::PasTracker pas_;
  law::Debounced vibration_;
  law::Debounced backpedal_;
  Q8_23 cadence_rad_s_{};
};

// Wheel speed from Hall sectors (Ho eq 19 over a whole electrical turn) or an encoder.
class WheelSpeedConditioner {
 public:
  explicit WheelSpeedConditioner(const ConditioningParams& params) noexcept;
  void step(const law::RawSensorInput& raw, law::FaultBook& book) noexcept;
  // Speed loss while the rider pushes and pedals (TSDZ2 OSF E08): limp mode.
  void check_loss(Q8_23 pedal_torque_nm, bool cadence_trusted, std::uint32_t dt_us,
                  law::FaultBook& book) noexcept;

  [[nodiscard]] Q8_23 speed_mps() const noexcept { return speed_mps_; }
  [[nodiscard]] std::uint32_t rejected() const noexcept { return rejected_total_; }

 private:
  [[nodiscard]] Q8_23 rate_mps(std::uint32_t edges, std::uint32_t time_us) const noexcept;

  ConditioningParams params_;
  Q8_23 circumference_m_{};
  law::WheelEdgeDecoder decoder_;
  law::EdgeTracker tracker_;
  std::uint32_t now_us_ = 0;
  std::uint32_t last_eval_us_ = 0;
  Q8_23 speed_mps_{};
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

}  // namespace ebike::fixed
