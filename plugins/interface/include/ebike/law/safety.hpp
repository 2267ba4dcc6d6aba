// The safety limiter's shared vocabulary: parameters, fault bits and the limited command.
// Both cores implement the same limiter (ebike::flt::SafetyLimiter, ebike::fixed::SafetyLimiter)
// against these types; docs/safety.md maps each EN 15194 clause to its enforcement.
//
// Conventions
// - Signs: as in interface.hpp. Positive torque drives forward; the limiter never outputs a
//   negative torque (it is an assist limiter, not a regen controller): output in [0, max].
// - Units are in the names. Rates (`*_rate_nm_s`) are N·m per second and use the Torque type
//   (Q8_23 in the fixed core: at most 255 N·m/s).
// - Rate: one step() per control tick; every duration-dependent quantity uses in.dt_s, so the
//   limiter is correct at any tick rate up to max_dt_s (default tuning is for 1 kHz).
// - Defaults are written once here as decimal literals: doubles in the float core, consteval
//   Q literals in the fixed core (no floating point reaches the fixed object code). The host
//   conversion (ebike/fixed/host/limiter_convert.hpp) gives the same values to 0.5 LSB.
#pragma once

#include <cstdint>

#include "ebike/law/interface.hpp"

namespace ebike::law {

// Maximum assistance speed profiles. EN 15194 (EU pedelec) is the default; the US class
// profiles are for markets where the 20 mph (class 1/2) or 28 mph (class 3) rule applies.
enum class SpeedProfile : std::uint8_t {
  kEn15194_25kmh = 0,   // 25 km/h = 6.9444 m/s
  kUsClass1_20mph = 1,  // 20 mph = 8.9408 m/s
  kUsClass3_28mph = 2,  // 28 mph = 12.51712 m/s
};

// The speed at and above which assist is zero, for a profile. An unknown profile value (a
// corrupted configuration) returns zero: the limiter then flags kBadConfig and never assists.
template <Numerics N>
constexpr typename N::Speed profile_speed_limit_mps(SpeedProfile profile) noexcept {
  switch (profile) {
    case SpeedProfile::kEn15194_25kmh:
      return typename N::Speed{25.0 / 3.6};
    case SpeedProfile::kUsClass1_20mph:
      return typename N::Speed{20.0 * 0.44704};
    case SpeedProfile::kUsClass3_28mph:
      return typename N::Speed{28.0 * 0.44704};
  }
  return typename N::Speed{};
}

// Limiter parameters. Every field has a documented default; the defaults are the tuning for a
// 250 W rear hub motor on a 28" wheel at a 1 kHz tick.
template <Numerics N>
struct LimiterParams {
  using Torque = typename N::Torque;
  using AngularSpeed = typename N::AngularSpeed;
  using Speed = typename N::Speed;
  using Duration = typename N::Duration;
  using Power = typename N::Power;
  using Length = typename N::Length;

  // --- Maximum assistance speed (EN 15194 4.2.5 / US class rules) ---
  SpeedProfile speed_profile = SpeedProfile::kEn15194_25kmh;
  // Linear fade band below the limit: full assist at (limit - band), zero at the limit.
  // 2 km/h. Zero band = step cut at the limit.
  Speed fade_band_mps{2.0 / 3.6};

  // --- Pedalling detection (EN 15194 4.2.2: assist only while pedalling forward) ---
  // Cadence above which the rider is pedalling forward: 1 rad/s ≈ 9.5 rpm.
  AngularSpeed cadence_threshold_rad_s{1.0};
  // Starts from standstill: forward pedal torque above start_torque_nm counts as pedalling
  // while the cadence sensor has not yet seen motion, but only below torque_start_max_speed_mps
  // (above it a pedalling rider turns the cranks, so a static foot on the pedal is not assist).
  bool torque_start_enabled = true;
  Torque start_torque_nm{10.0};
  Speed torque_start_max_speed_mps{1.5};

  // --- Cut-off when pedalling stops (EN 15194 4.2.3: within 2 m; our target 0.5 m) ---
  // Time the fast ramp takes from max_torque_nm to zero (any torque reaches zero in at most
  // this time). 20 ms = 0.139 m at 25 km/h. Zero = immediate cut. Budget in docs/safety.md.
  Duration cutoff_ramp_s{0.020};
  // Backstop: once the wheel has rolled this far since pedalling stopped, the output is forced
  // to zero whatever the ramp state (covers a mis-tuned ramp). 0.25 m.
  Length cutoff_distance_m{0.25};

  // --- Slew limits for the law's own changes (no hunting) ---
  Torque rise_rate_nm_s{50.0};   // 0 → 50 N·m in 1 s
  Torque fall_rate_nm_s{100.0};  // voluntary decrease; safety cuts use their own ramps

  // --- Walk assist (EN 15194 4.2.6: button held, ≤ 6 km/h, the only assist without pedalling) ---
  Speed walk_max_speed_mps{6.0 / 3.6};  // zero at and above; must not exceed 6 km/h
  Speed walk_fade_band_mps{1.0 / 3.6};  // linear fade over the last 1 km/h
  Torque walk_max_torque_nm{15.0};

  // --- Motor rating ---
  Torque max_torque_nm{50.0};   // rated torque at the wheel (hub motor output)
  Power max_power_w{250.0};     // torque × wheel angular speed ≤ this (EN 15194 rated 250 W)
  Length wheel_radius_m{0.35};  // wheel angular speed = wheel_speed / wheel_radius

  // --- Plausibility ranges: outside them an input is implausible (hazardous, latched) ---
  // Chosen well inside the fixed-point ranges so that a saturated Q value is out of range.
  Torque max_pedal_torque_nm{200.0};                    // |pedal torque|
  AngularSpeed max_cadence_rad_s{30.0};                 // |cadence|, ≈ 290 rpm
  Speed max_wheel_speed_mps{30.0};                      // |wheel speed|, 108 km/h
  Duration max_dt_s{0.05};                              // 0 < dt ≤ this
  Torque max_command_nm{200.0};                         // |requested torque| from the law
  Torque max_estimate_torque_nm{200.0};                 // |est_rider_torque_nm| when estimate_valid
  typename N::Gradient max_estimate_gradient_rad{1.0};  // |est_gradient_rad| when estimate_valid
};

// Fault and condition bits. The low half are conditions that clear by themselves (reported,
// not latched); the high half are hazardous faults that latch until rider_reset().
enum class SafetyFault : std::uint32_t {
  kNone = 0,
  // Conditions (self-clearing).
  kBrake = 1u << 0,           // brake lever: immediate zero
  kNotPedalling = 1u << 1,    // no forward pedalling: fast cut-off ramp
  kCutoffDistance = 1u << 2,  // cut-off distance backstop reached: forced zero
  kAssistOff = 1u << 3,       // assist level 0
  kSpeedFade = 1u << 4,       // inside the fade band: output reduced
  kOverSpeed = 1u << 5,       // at or above the assist (or walk) speed limit: zero
  kWalk = 1u << 6,            // walk assist active (button held)
  kTorqueLimited = 1u << 7,   // command clamped to [0, max torque] (or walk torque)
  kPowerLimited = 1u << 8,    // torque × wheel angular speed clamped to max power
  kSlewLimited = 1u << 9,     // output lags the target because of the rise/fall rate
  // Hazardous faults (latched).
  kBadPedalTorque = 1u << 16,
  kBadCrankAngle = 1u << 17,
  kBadCadence = 1u << 18,
  kBadWheelSpeed = 1u << 19,
  kBadDt = 1u << 20,
  kBadAssistLevel = 1u << 21,
  kBadEstimate = 1u << 22,
  kBadCommand = 1u << 23,
  kBadConfig = 1u << 24,  // invalid LimiterParams: permanent, rider_reset() does not clear it
};

inline constexpr std::uint32_t kHazardousFaultMask = 0xFFFF0000u;

constexpr std::uint32_t to_bits(SafetyFault f) noexcept { return static_cast<std::uint32_t>(f); }
constexpr SafetyFault operator|(SafetyFault a, SafetyFault b) noexcept {
  return static_cast<SafetyFault>(to_bits(a) | to_bits(b));
}
constexpr SafetyFault operator&(SafetyFault a, SafetyFault b) noexcept {
  return static_cast<SafetyFault>(to_bits(a) & to_bits(b));
}
constexpr SafetyFault& operator|=(SafetyFault& a, SafetyFault b) noexcept { return a = a | b; }
// True when any bit of `bits` is set in `faults`.
constexpr bool any_of(SafetyFault faults, SafetyFault bits) noexcept {
  return (to_bits(faults) & to_bits(bits)) != 0u;
}
constexpr bool is_hazardous(SafetyFault faults) noexcept {
  return (to_bits(faults) & kHazardousFaultMask) != 0u;
}

// What decided this tick's output, in priority order (the first that applies wins).
enum class LimiterState : std::uint8_t {
  kLatched = 0,  // hazardous fault latched (this tick or earlier): zero until rider_reset()
  kBraking = 1,  // brake: zero
  kWalk = 2,     // walk assist (button held)
  kAssist = 3,   // pedalling, assist level > 0: the law's command, limited
  kCutoff = 4,   // not pedalling / level 0 / walk released: fast ramp to zero (or at zero)
};

// The limiter's output for one tick.
template <Numerics N>
struct LimitedCommand {
  typename N::Torque motor_torque_nm{};     // what goes to the motor, in [0, max_torque_nm]
  SafetyFault faults = SafetyFault::kNone;  // conditions and faults active this tick
  bool latched = false;                     // a hazardous fault is latched (zero until reset)
  LimiterState state = LimiterState::kCutoff;

  [[nodiscard]] constexpr AssistCommand<N> command() const noexcept { return {motor_torque_nm}; }
};

}  // namespace ebike::law
