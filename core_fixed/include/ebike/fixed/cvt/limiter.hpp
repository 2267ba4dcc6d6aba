// Fixed-point twin of the CVT safety limiter (ebike/cvt/limiter.hpp): the same rules in the
// same order, in Q formats. Parameters arrive precomputed (host side,
// ebike/fixed/host/cvt_limiter_convert.hpp), so step() multiplies, adds, compares and divides
// only while a power bound is active (MG2: P / |w_wheel|; safe mode's MG1 torque cap:
// P_safe / |w_fw| = (P_safe / 14.6) / |w_wheel|); no floating point (cross-built with -mgeneral-regs-only), no heap, no
// exceptions, no I/O.
//
// Conventions
// - Signs and units as in ebike/cvt/limiter.hpp; signals in the formats of
//   ebike/fixed/cvt/signals.hpp: MG1 target MotorSpeed = Q12_19, MG2 torque Q8_23, speeds Q8_23.
// - Internal formats: fade factor Fraction = Q1_30; 1 / fade band Q5_26 (per m/s); power Q16_15;
//   the freewheel factor (1 + rho) / (rho K_ms) = 14.6 Q5_26; wheel radius Q0_31; the MG1 torque
//   cap, its bounds and its per-tick rise Q8_23 (Torque); the stop window in ticks.
// - Plausibility: fixed values cannot be NaN. The host converts a NaN / inf command to a
//   saturated word (from_measurement), and the fault ranges (fault_range_factor x bound) sit
//   well inside the Q ranges, so a saturated command latches the same fault as a NaN does in
//   the float core. The same holds for the Estimate's plausibility bounds.
// - The MG1 torque cap follows the float twin's rule (docs/cvt-control.md "The stop brake"):
//   the base cap b = min(limit, b_prev + mg1_cap_step_nm) (limit T_max, or the safe cap in
//   safe mode); in safe mode the applied cap is min(T_max, max(b, beta)), beta = min(L, R) the
//   stop brake, sized on each safe entry from the run out of safe mode just ended (a pending
//   brake merges: its impulse by a sum saturated at T_stop W). The run's
//   impulse and the brake's R are sums of Q8_23 words x ticks in int64 raw LSB (exact, no
//   division: the brake's length is implicit in R / L), saturated at min(T_stop, T_max) x
//   stop_ticks; status().stop_window marks the ticks with a brake (beta > 0).
// - Rate: one step per control tick (per-tick steps precomputed for the nominal dt).
#pragma once

#include <cstdint>

#include "ebike/fixed/cvt/signals.hpp"
#include "ebike/fixed/q.hpp"

namespace ebike::fixed::cvt {

// Same bit values as ebike::cvt::CvtLimiterFault (core_fixed cannot include the float core).
enum CvtLimiterFault : std::uint32_t {
  kCvtLimNone = 0,
  kCvtLimEstimateInvalid = 1u << 0,
  kCvtLimAssistOff = 1u << 1,
  kCvtLimBrake = 1u << 2,
  kCvtLimSpeedFade = 1u << 3,
  kCvtLimOverSpeed = 1u << 4,
  kCvtLimPowerLimited = 1u << 5,
  kCvtLimMg2Slew = 1u << 6,
  kCvtLimMg1Clamped = 1u << 7,
  kCvtLimMg1Slew = 1u << 8,
  kCvtLimForcedSafe = 1u << 9,
  kCvtLimMg1TorqueCap = 1u << 10,
  kCvtLimBadMg1Command = 1u << 16,
  kCvtLimBadMg2Command = 1u << 17,
  kCvtLimBadConfig = 1u << 24,
};
inline constexpr std::uint32_t kCvtLimLatchedMask = 0xFFFF0000u;

using Q5_26 = Q<5, 26>;
using Fraction = Q1_30;

// Every constant the step needs, in its Q format (host::to_fixed builds it from the float
// ebike::cvt::CvtLimiterParams; names follow the float fields and derived members).
struct CvtLimiterParams {
  BikeSpeed assist_cutoff_speed_mps{};
  Q5_26 inv_fade{};  // 1 / cutoff_fade_mps, per m/s
  Torque mg2_max_torque_nm{};
  Q16_15 mg2_max_power_w{};
  Torque mg2_step_nm{};  // per tick
  MotorSpeed mg1_max_speed_rad_s{};
  MotorSpeed mg1_step_rad_s{};   // per tick
  MotorSpeed safe_step_rad_s{};  // per tick, safe mode
  Q5_26 willis_wheel{};          // (1 + rho) / (rho K_ms)
  Q0_31 wheel_radius_m{};
  MotorSpeed mg1_fault_rad_s{};  // fault_range_factor x mg1_max_speed_rad_s
  Torque mg2_fault_nm{};         // fault_range_factor x mg2_max_torque_nm
  BikeSpeed max_bike_speed_mps{};
  ShaftSpeed max_wheel_speed_rad_s{};
  Torque mg1_max_torque_nm{};        // normal-mode MG1 torque cap
  Torque mg1_safe_stop_torque_nm{};  // safe-mode cap during the stop window
  Q16_15 safe_cap_wheel_w{};         // safe_drive_power_w rho K_ms / (1 + rho): cap x |w_wheel|
  Torque mg1_cap_step_nm{};          // rise of the cap per tick
  std::uint32_t stop_ticks = 0;      // safe_stop_time_s in ticks
  bool config_ok = true;             // the host converter's verdict on the float parameters
};

// Mirror of ebike::cvt::CvtLimiterStatus.
struct CvtLimiterStatus {
  std::uint32_t fault_bits = 0;
  bool safe_mode = false;
  bool bad_command = false;  // this tick's command was non-finite or far out of range
  bool speed_cut = false;
  bool power_limited = false;
  bool rate_limited = false;
  bool estimate_ok = false;
  MotorSpeed freewheel_mg1_rad_s{};
  Torque mg2_bound_nm{};
  Torque mg1_torque_cap_nm{};
  Torque mg1_base_cap_nm{};  // the base cap b
  Torque mg1_brake_nm{};     // the stop brake beta of this tick (0: none)
  bool stop_window = false;  // safe mode with a stop brake pending (beta applied)
};

struct CvtLimiterInput {
  Command command{};
  Estimate estimate{};
  std::uint8_t assist_level = 0;
  bool brake = false;
  bool force_safe = false;
};

class CvtLimiter {
 public:
  explicit CvtLimiter(const CvtLimiterParams& params) noexcept;

  Command step(const CvtLimiterInput& in) noexcept;
  void reset() noexcept;

  [[nodiscard]] const CvtLimiterStatus& status() const noexcept { return status_; }
  [[nodiscard]] const CvtLimiterParams& params() const noexcept { return p_; }
  [[nodiscard]] bool latched() const noexcept { return (latched_bits_ & kCvtLimLatchedMask) != 0; }
  [[nodiscard]] const Command& output() const noexcept { return out_; }
  // The stop brake's state after the last step (tests): its level L and the impulse R still
  // pending, in Q8_23 LSB x ticks (0: none).
  [[nodiscard]] Torque brake_level_nm() const noexcept { return brake_level_; }
  [[nodiscard]] std::int64_t brake_impulse_q23_ticks() const noexcept { return brake_impulse_; }

 private:
  Torque mg1_cap(Torque limit, bool safe_mode, CvtLimiterStatus& st) noexcept;

  CvtLimiterParams p_;
  // The MG1 cap's state, as the float twin's; impulses in Q8_23 LSB x ticks. Starts as after a
  // normal ride: the first safe entry gets T_stop for stop_ticks.
  Torque stop_torque_{};            // min(T_stop, T_max)
  std::int64_t impulse_max_ = 0;    // stop_torque_ x stop_ticks
  Torque base_cap_{};               // b
  Torque run_peak_{};               // peak of the applied cap out of safe mode
  std::int64_t run_impulse_ = 0;    // its sum
  Torque brake_level_{};            // L
  std::int64_t brake_impulse_ = 0;  // R, 0: no brake pending
  bool was_safe_ = false;
  std::uint32_t latched_bits_ = 0;
  Command out_{};
  CvtLimiterStatus status_{};
};

}  // namespace ebike::fixed::cvt
