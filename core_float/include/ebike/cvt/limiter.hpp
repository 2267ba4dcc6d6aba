// The safety limiter of the power-split CVT e-bike (seed 002): every CVT control law's Command
// passes it before the two motors. It enforces the EN 15194 rules on MG2 (the support motor in
// the front hub) whatever the law asks, bounds and slews the MG1 speed target, and owns the
// safe mode: MG2 off and MG1 driven to the "electronic freewheel" speed at which the crank
// stands still while the bike rolls on, with MG1's torque capped so that the gear set cannot
// drive the wheel (Command::mg1_torque_limit_nm). Rules, defaults and their derivation:
// docs/cvt-control.md ("CVT safety limiter"); the hub-drive limiter it mirrors: docs/safety.md.
//
// Conventions
// - Signs as in ebike/cvt/drivetrain.hpp: positive speeds and torques drive the bike forward;
//   negative MG2 torque regenerates.
// - SI units, doubles. MG1 is speed-controlled (target in rad/s at the MG1 shaft), MG2
//   torque-controlled (N·m at the front wheel).
// - Rate: one step per control tick of params.dt_s (1 kHz); rates are per second and turned
//   into per-tick steps in the constructor.
// - Order of the rules in step() (the same in the fixed twin, ebike/fixed/cvt/limiter.hpp):
//   1 validate the command (non-finite or beyond fault_range_factor x its bound: latch);
//   2 validate the Estimate (invalid, non-finite or implausible: MG2 0, not latched);
//   3 safe mode (force_safe or latched): MG2 0, MG1 ramps to the freewheel speed;
//   4 MG2 gate: level 0, brake -> 0 at once;
//   5 MG2 slew toward the request clamped to +-mg2_max_torque_nm;
//   6 MG2 envelope (clips at once, after the slew so it is never exceeded): speed fade to 0 at
//     the cut-off, drive power |T w_wheel| <= P;
//   7 MG1: clamp to +-mg1_max_speed_rad_s, slew at mg1_max_accel_rad_s2;
//   and every tick (after 2) the MG1 torque cap. A BASE cap b slews toward its limit, T_max in
//   normal mode and, in safe mode, min(T_max, P_safe / |w_fw|) (w_fw = (1 + rho) / (rho K_ms)
//   w_wheel, so that the drive power the gear set can put into the wheel, cap x |w_fw|, is <=
//   safe_drive_power_w; T_max at standstill; 0 without a plausible Estimate): b = min(limit,
//   b_prev + T_max dt / safe_stop_time_s), i.e. it falls at once and rises bumplessly. The
//   APPLIED cap is b, except in safe mode while a stop brake is pending: min(T_max, max(b, beta))
//   with beta = min(L, R) (docs/cvt-control.md "The stop brake"). The brake is sized on each
//   entry into safe mode from what the cap let MG1 do during the run out of safe mode just
//   ended (impulse matching): level L = min(T_stop, peak cap of the run), impulse R = the sum
//   of the run's caps x 1 tick (saturated at T_stop W, W = safe_stop_time_s in ticks), merged with a brake still
//   pending (L = max(L_new, min(L_old, R_old)), R = min(T_stop W, R_old + R_new)); each safe
//   tick spends beta from R. After a normal ride long enough to re-earn T_stop W (>= 141 ticks
//   at the defaults after a safe episode) that is T_stop for exactly W ticks; a flapping
//   force_safe gets back only what its exits had, never a re-armed window. The level is never
//   above the exit's peak cap or the pending brake's level. Out of safe mode the slew
//   continues from b, not from the brake (a fall is no kick on the rider's legs).
// - Output always finite and bounded: |MG1| <= mg1_max_speed_rad_s, |MG2| <= mg2_max_torque_nm,
//   0 <= MG1 torque cap <= mg1_max_torque_nm.
// - No heap, no exceptions, no I/O; step() is O(1).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/signals.hpp"

namespace ebike::cvt {

// Fault and condition bits of CvtLimiterStatus::fault_bits. Bits 16 and up latch until
// reset(); the low half describes this tick only.
enum CvtLimiterFault : std::uint32_t {
  kCvtLimNone = 0,
  kCvtLimEstimateInvalid = 1u << 0,  // estimate invalid / implausible: MG2 0 this tick
  kCvtLimAssistOff = 1u << 1,        // level 0: MG2 0
  kCvtLimBrake = 1u << 2,            // brake: MG2 0
  kCvtLimSpeedFade = 1u << 3,        // MG2 bound reduced by the speed fade
  kCvtLimOverSpeed = 1u << 4,        // at or above the cut-off: MG2 0
  kCvtLimPowerLimited = 1u << 5,     // MG2 clipped to the power bound
  kCvtLimMg2Slew = 1u << 6,          // MG2 lags the request (slew)
  kCvtLimMg1Clamped = 1u << 7,       // MG1 target clamped to +-max
  kCvtLimMg1Slew = 1u << 8,          // MG1 target lags the request (slew)
  kCvtLimForcedSafe = 1u << 9,       // safe mode requested by the caller
  kCvtLimMg1TorqueCap = 1u << 10,    // MG1 torque cap below mg1_max_torque_nm (safe mode, rise)
  kCvtLimBadMg1Command = 1u << 16,   // non-finite or out-of-range MG1 target (latched)
  kCvtLimBadMg2Command = 1u << 17,   // non-finite or out-of-range MG2 torque (latched)
  kCvtLimBadConfig = 1u << 24,       // invalid parameters: permanent safe mode
};
inline constexpr std::uint32_t kCvtLimLatchedMask = 0xFFFF0000u;

// The highest cadence the safe stop is designed for: 130 rpm, 1.9 x the law's omega_opt
// (70 rpm), a rider who spun the crank well past the law's target (docs/cvt-control.md).
inline constexpr double kSafeStopCadenceRadS = 130.0 * 2.0 * 3.14159265358979323846 / 60.0;

// Time for MG1 at a constant torque torque_nm (the stop torque, saturating its speed loop) to
// bring the crank from cadence_rad_s to rest: rigid chain, no rider torque, legs' inertia in
// J_crank, no leg damping and no road load, MG1 braking from the first tick. From the Lagrange
// model (drivetrain.hpp accelerations(), docs/cvt-model.md sec. 2) with Q = (T / K_ms, 0):
//   d w_crank / dt = ((1 + rho) a_carrier - rho a_sun) / K_rc = -rho J_c T / (K_ms K_rc det M)
// so t = w_crank K_ms K_rc det M / (rho J_c T) (derivation: docs/cvt-control.md "The stop
// torque's lower bound"). A NECESSARY condition, not a sufficient one: a torque whose t exceeds
// the window cannot stop that crank in time; one that passes may still miss it, because the
// real stop also waits for the safe speed target's ramp (up to ~47 ms, docs/cvt-control.md).
// +inf for a torque <= 0 (or NaN): such a torque never stops the crank.
inline double crank_stop_time_s(const DrivetrainParams& d, double torque_nm,
                                double cadence_rad_s) noexcept {
  if (!(torque_nm > 0.0)) return std::numeric_limits<double>::infinity();
  const auto a = accelerations(d, DriveTorques{torque_nm, 0.0, 0.0, 0.0});
  const double crank_decel_rad_s2 = -crank_speed(d, a[0], a[1]);
  if (!(crank_decel_rad_s2 > 0.0)) return std::numeric_limits<double>::infinity();
  return cadence_rad_s / crank_decel_rad_s2;
}

// The stop window the limiter really runs: safe_stop_time_s rounded to whole ticks of dt_s (up
// to dt / 2 shorter than safe_stop_time_s), the count both cores use; fmin keeps an absurd
// T / dt inside 32 bits.
inline std::uint32_t stop_window_ticks(double safe_stop_time_s, double dt_s) noexcept {
  return static_cast<std::uint32_t>(std::llround(std::fmin(safe_stop_time_s / dt_s, 4.0e9)));
}
inline double stop_window_s(double safe_stop_time_s, double dt_s) noexcept {
  return static_cast<double>(stop_window_ticks(safe_stop_time_s, dt_s)) * dt_s;
}

// Below this MG1 torque no crank at kSafeStopCadenceRadS can stop within window_s (t is
// inversely proportional to T): the necessary condition above, solved for the torque.
inline double least_stop_torque_nm(const DrivetrainParams& d, double window_s) noexcept {
  return crank_stop_time_s(d, 1.0, kSafeStopCadenceRadS) / window_s;
}

struct CvtLimiterParams {
  DrivetrainParams drivetrain{};
  double dt_s = 1.0e-3;
  // MG2 support ends at 25 km/h (EN 15194 4.2.6.2).
  double assist_cutoff_speed_mps = 25.0 / 3.6;
  // Linear fade over the last 2 km/h below the cut-off, as the hub limiter's fade band
  // (docs/safety.md): continuous in v, so no hunting at the limit.
  double cutoff_fade_mps = 2.0 / 3.6;
  double mg2_max_torque_nm = 40.0;  // as the law's mg2_max_torque_nm (seed 002 sec. 3.3.4)
  double mg2_max_power_w = 250.0;   // continuous rated power of the support (EN 15194)
  // Slew of the MG2 command: 40 N·m in 20 ms. The law's support follows the rider's stroke twice
  // a crank turn (seed 002 sec. 2.1.3): at 70 rpm and f_s = 4 an 8 N·m Wilberts rider swings MG2
  // by +-42 N·m at 2.33 Hz, <= 615 N·m/s, which passes 3x; faster steps are spread over 20 ms.
  double mg2_max_rate_nm_s = 2000.0;
  // As the control law's saturation: mg1_speed_saturation x no-load speed = 0.95 x 4000 rpm.
  double mg1_max_speed_rad_s = 0.95 * 418.87902047863906;
  // Slew of the MG1 target: from -max to +max in safe_stop_time_s, so the slew never delays the
  // safe stop nor the law's own ramps (its steepest, the step-through fallback, is 419 rad/s^2).
  double mg1_max_accel_rad_s2 = 2.0 * 0.95 * 418.87902047863906 / 0.2;
  double safe_stop_time_s = 0.2;  // safe mode: the crank stops within this
  // MG1 torque cap (Command::mg1_torque_limit_nm). Normal mode: MG1's stall torque, the plant's
  // Mg1Params::stall_torque_nm, i.e. no cap beyond the motor's own limit.
  double mg1_max_torque_nm = 12.0;
  // Safe mode, after the stop: the drive power the gear set may put into the wheel, cap x
  // (1 + rho) / (rho K_ms) |w_wheel|. 10 % of EN 15194's 250 W; at 20 km/h a quarter of the
  // 94 W road load, so a bike in safe mode slows down as a freewheeling one does.
  double safe_drive_power_w = 25.0;
  // Safe mode, its first safe_stop_time_s: the cap that lets MG1 stop a crank turning at up to
  // 130 rpm (1.9 omega_opt) within safe_stop_time_s: J_eff K_rc w_crank / (rho K_ms) = 0.49 N·m s
  // in the 153 ms left after the safe target's ramp (3.2 undamped; the legs' damping makes 3.0
  // enough: 196 ms measured); derivation in docs/cvt-control.md. The limiter refuses a set in
  // which the torque it applies, min(this, mg1_max_torque_nm), has a crank_stop_time_s at
  // kSafeStopCadenceRadS longer than the window it runs (stop_window_s): below 2.457 N·m for
  // the seed 002 bike and 200 ms no stop in time is possible (a necessary condition only: 2.459
  // N·m measured 539 ms with the worst target ramp; docs/cvt-control.md).
  double mg1_safe_stop_torque_nm = 3.0;
  // Command plausibility: beyond this multiple of its bound a command is a corrupted word, not
  // a law asking slightly too much (that is clamped): fault, latched.
  double fault_range_factor = 2.0;
  // Estimate plausibility (as the law's, ebike/cvt/control.hpp): beyond, MG2 0 this tick.
  double max_bike_speed_mps = 30.0;
  double max_wheel_speed_rad_s = 100.0;
};

struct CvtLimiterInput {
  Command command{};
  Estimate estimate{};
  std::uint8_t assist_level = 0;
  bool brake = false;
  bool force_safe = false;
};

struct CvtLimiterStatus {
  std::uint32_t fault_bits = 0;  // CvtLimiterFault bits: this tick's plus the latched ones
  bool safe_mode = false;
  bool bad_command = false;          // this tick's command was non-finite or far out of range
  bool speed_cut = false;            // the speed fade reduced the MG2 bound (or cut it to 0)
  bool power_limited = false;        // MG2 clipped to P / |w_wheel|
  bool rate_limited = false;         // MG1 or MG2 slewed this tick
  bool estimate_ok = false;          // the Estimate passed the plausibility checks
  double freewheel_mg1_rad_s = 0.0;  // MG1 speed holding the crank still (safe-mode target)
  double mg2_bound_nm = 0.0;         // |MG2| allowed this tick after fade and power
  double mg1_torque_cap_nm = 0.0;    // the MG1 torque cap sent this tick
  double mg1_base_cap_nm = 0.0;      // the base cap b (the slewed cap without the brake)
  double mg1_brake_nm = 0.0;         // the stop brake beta applied this tick (0: none)
  bool stop_window = false;          // safe mode with a stop brake pending (beta applied)
};

class CvtLimiter {
 public:
  explicit CvtLimiter(const CvtLimiterParams& params = {}) noexcept;

  Command step(const CvtLimiterInput& in) noexcept;
  // Rider reset: clears latched faults (not kCvtLimBadConfig); both targets and the MG1 torque
  // cap continue from where they are (MG2 is already 0 after a latch; MG1 is spinning: no jump).
  void reset() noexcept;

  [[nodiscard]] const CvtLimiterStatus& status() const noexcept { return status_; }
  [[nodiscard]] const CvtLimiterParams& params() const noexcept { return p_; }
  [[nodiscard]] bool latched() const noexcept { return (latched_bits_ & kCvtLimLatchedMask) != 0; }
  [[nodiscard]] const Command& output() const noexcept { return out_; }
  // The stop brake's state after the last step (tests, telemetry): its level L and the impulse
  // R still pending (N·m x ticks; 0: none).
  [[nodiscard]] double brake_level_nm() const noexcept { return brake_level_nm_; }
  [[nodiscard]] double brake_impulse_nm_ticks() const noexcept { return brake_impulse_; }

 private:
  // The applied MG1 torque cap of this tick from the base cap's limit (T_max, or the safe cap),
  // updating the base cap, the run's impulse / peak and the stop brake; fills st's cap fields.
  double mg1_cap(double limit_nm, bool safe_mode, CvtLimiterStatus& st) noexcept;

  CvtLimiterParams p_;
  double willis_wheel_ = 0.0;  // freewheel MG1 speed per rad/s of wheel: (1 + rho) / (rho K_ms)
  double mg2_step_nm_ = 0.0;   // per tick
  double mg1_step_rad_s_ = 0.0;
  double safe_step_rad_s_ = 0.0;
  double inv_fade_ = 0.0;
  double cap_step_nm_ = 0.0;       // rise of the MG1 torque cap per tick
  double safe_cap_wheel_w_ = 0.0;  // P_safe / ((1 + rho) / (rho K_ms)): safe cap x |w_wheel|
  double stop_torque_nm_ = 0.0;    // min(T_stop, T_max): the brake's highest level
  double impulse_max_ = 0.0;       // stop_torque_nm_ x W [N·m tick]: the normal ride's stop
  // The MG1 cap's state (docs/cvt-control.md "The stop brake"); the limiter starts as after a
  // normal ride (the crank may turn when it starts): the first safe entry gets T_stop for W.
  double base_cap_nm_ = 0.0;     // b
  double run_impulse_ = 0.0;     // sum of the applied cap out of safe mode [N·m tick]
  double run_peak_nm_ = 0.0;     // its peak
  double brake_level_nm_ = 0.0;  // L
  double brake_impulse_ = 0.0;   // R [N·m tick], 0: no brake pending
  bool was_safe_ = false;
  std::uint32_t latched_bits_ = 0;
  Command out_{};
  CvtLimiterStatus status_{};
};

}  // namespace ebike::cvt
