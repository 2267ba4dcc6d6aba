// Input conditioning (issue 4): the shared vocabulary of the stage that turns raw sensor
// readings into a law::AssistInput, a fault word and an assist scale. Both cores implement
// the stage (ebike::flt::ConditioningStage, ebike::fixed::ConditioningStage) against these
// types; docs/conditioning.md describes the algorithm, docs/faults.md the fault model.
//
// Conventions
// - Raw readings are integers (ADC counts, quadrature edge counters, Hall sector codes,
//   encoder counts) and time is integer microseconds (dt_us per tick): the MCU's own units.
// - Every timer, counter and the integer state machines below (edge bookkeeping, offset
//   learning on counts, electrical window checks, the fault book) are numerics-free and shared
//   by both cores, so the two cores take the same integer decisions; only the conversions to
//   physical units (calibration table, filter, rates, thresholds in N·m or m/s) exist twice.
// - Offsets are held in 1/256 ADC count (`*_x256`), exact in both cores.
// - Durations in the parameters are integer milliseconds (`*_ms`), compared against
//   accumulated microseconds: at 1 kHz a 2 ms rule fires on the 2nd tick.
// - Signs: as in interface.hpp (forward positive). The torque sensor reads no backward torque.
// - No heap, no exceptions, no floating point in this header's code (the fixed core uses it).
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "ebike/law/interface.hpp"

namespace ebike::law {

// ---------------------------------------------------------------- raw input

inline constexpr std::size_t kMaxCalibrationPoints = 8;
inline constexpr std::uint8_t kNoHallSector = 0xFF;  // Hall code 000 or 111: not a sector

enum class WheelSource : std::uint8_t { kHall = 0, kEncoder = 1 };

// What the stage reads each tick. The simulator's SensorFrame maps onto it one to one
// (tests/conditioning/conditioning_support.hpp); the daemon's backends fill it from hardware.
struct RawSensorInput {
  std::uint32_t dt_us = 1000;                // tick length (1 ms at 1 kHz)
  std::uint16_t torque_adc_counts = 0;       // torque sensor ADC reading
  std::int32_t pas_edge_count = 0;           // quadrature edge counter, forward up; wraps mod 2^32
  std::uint8_t hall_sector = kNoHallSector;  // hub Hall sector 0..5 (kNoHallSector: invalid)
  std::int32_t encoder_count = 0;            // wheel encoder counter; wraps mod 2^32
  // Absolute crank sensor, where fitted (ConditioningParams::crank_abs_counts_per_rev != 0):
  // its reading, taken mod counts_per_rev, forward up.
  std::uint16_t crank_abs_counts = 0;
  std::uint8_t assist_level = 0;
  bool brake = false;
  bool walk = false;
};

// ---------------------------------------------------------------- fault model

// One fault model for the product. The code is the bit index in the fault word.
enum class FaultCode : std::uint8_t {
  kTorqueCalibrating = 0,        // start-up offset window not over yet
  kTorqueOffsetDeferred = 1,     // foot on the pedal at power-on: nominal offset in use
  kTorqueOffsetImplausible = 2,  // learnt zero below the plausibility window
  kTorqueOpen = 3,               // reading below the valid window (open wire, lost supply)
  kTorqueShort = 4,              // reading above the valid window (short to supply)
  kTorqueSaturated = 5,          // reading above the top calibration point: clamped
  kTorqueStuck = 6,              // flat torque over whole crank turns while pedalling
  kTorqueWithoutCadence = 7,     // torque for seconds with no crank motion (VESC PR 726)
  kCadenceVibration = 8,         // PAS edges rejected: reversals before a consistent run
  kBackpedal = 9,                // pedalling backward: cadence zero
  kWheelSpeedLost = 10,          // pushing and pedalling, no wheel signal (TSDZ2 OSF E08)
  kWheelImplausible = 11,        // wheel speed jump rejected / skipped Hall sector
  kHallInvalid = 12,             // Hall code 000/111 (open Hall wire)
  kBadConfig = 13,               // invalid ConditioningParams: permanent, never assists
};
inline constexpr std::size_t kFaultCount = 14;

enum class FaultSeverity : std::uint8_t {
  kInfo = 0,     // reported only, assist unchanged
  kReduced = 1,  // limp: assist scaled by ConditioningParams::limp_scale
  kZero = 2,     // assist zero while active
  kLatched = 3,  // assist zero until rider_reset()
};

enum class ClearRule : std::uint8_t {
  kWhenAbsent = 0,   // clears when the condition has been absent for clear_ms
  kOnPedalling = 1,  // clears on a trusted forward cadence (consistent PAS edges)
  kRiderReset = 2,   // only rider_reset() clears it
};

struct FaultSpec {
  FaultCode code;
  std::string_view name;
  FaultSeverity severity;
  ClearRule clear;
  // Zero-assist faults that reoccur this often since the last rider reset latch (an
  // intermittent connector must not give assist in bursts). 0 = never escalates.
  std::uint8_t latch_after;
};

inline constexpr std::array<FaultSpec, kFaultCount> kFaultTable{{
    {FaultCode::kTorqueCalibrating, "torque_calibrating", FaultSeverity::kZero,
     ClearRule::kWhenAbsent, 0},
    {FaultCode::kTorqueOffsetDeferred, "torque_offset_deferred", FaultSeverity::kInfo,
     ClearRule::kWhenAbsent, 0},
    {FaultCode::kTorqueOffsetImplausible, "torque_offset_implausible", FaultSeverity::kLatched,
     ClearRule::kRiderReset, 0},
    {FaultCode::kTorqueOpen, "torque_open", FaultSeverity::kZero, ClearRule::kWhenAbsent, 3},
    {FaultCode::kTorqueShort, "torque_short", FaultSeverity::kZero, ClearRule::kWhenAbsent, 3},
    {FaultCode::kTorqueSaturated, "torque_saturated", FaultSeverity::kInfo, ClearRule::kWhenAbsent,
     0},
    {FaultCode::kTorqueStuck, "torque_stuck", FaultSeverity::kLatched, ClearRule::kRiderReset, 0},
    {FaultCode::kTorqueWithoutCadence, "torque_without_cadence", FaultSeverity::kZero,
     ClearRule::kOnPedalling, 0},
    {FaultCode::kCadenceVibration, "cadence_vibration", FaultSeverity::kInfo,
     ClearRule::kWhenAbsent, 0},
    {FaultCode::kBackpedal, "backpedal", FaultSeverity::kInfo, ClearRule::kWhenAbsent, 0},
    {FaultCode::kWheelSpeedLost, "wheel_speed_lost", FaultSeverity::kReduced,
     ClearRule::kWhenAbsent, 0},
    {FaultCode::kWheelImplausible, "wheel_implausible", FaultSeverity::kInfo,
     ClearRule::kWhenAbsent, 0},
    {FaultCode::kHallInvalid, "hall_invalid", FaultSeverity::kReduced, ClearRule::kWhenAbsent, 0},
    {FaultCode::kBadConfig, "bad_config", FaultSeverity::kLatched, ClearRule::kRiderReset, 0},
}};

constexpr std::uint32_t fault_bit(FaultCode c) noexcept { return 1u << static_cast<unsigned>(c); }
constexpr const FaultSpec& fault_spec(FaultCode c) noexcept {
  return kFaultTable[static_cast<std::size_t>(c)];
}

// Bits by severity, for the limiter/daemon/telemetry.
constexpr std::uint32_t fault_mask(FaultSeverity s) noexcept {
  std::uint32_t m = 0;
  for (const FaultSpec& f : kFaultTable) {
    if (f.severity == s) m |= fault_bit(f.code);
  }
  return m;
}
inline constexpr std::uint32_t kReducedAssistMask = fault_mask(FaultSeverity::kReduced);
inline constexpr std::uint32_t kZeroAssistMask =
    fault_mask(FaultSeverity::kZero) | fault_mask(FaultSeverity::kLatched);

// Active faults, latches and per-fault occurrence counters. Detectors say each tick whether
// their condition holds (after their own debouncing); the book applies the clearing rules
// that do not depend on a detector (latching, escalation) and counts rising edges.
class FaultBook {
 public:
  // Raise (counting a new occurrence) or clear `code`. Clearing a latched fault is ignored.
  constexpr void set(FaultCode code, bool active) noexcept {
    const std::uint32_t bit = fault_bit(code);
    const FaultSpec& spec = fault_spec(code);
    if (active) {
      if ((active_ & bit) == 0u) {
        const auto i = static_cast<std::size_t>(code);
        if (counters_[i] < 0xFFFFu) ++counters_[i];
        if (since_reset_[i] < 0xFFu) ++since_reset_[i];
        if (spec.severity == FaultSeverity::kLatched ||
            (spec.latch_after != 0 && since_reset_[i] >= spec.latch_after)) {
          latched_ |= bit;
        }
      }
      active_ |= bit;
    } else if ((latched_ & bit) == 0u) {
      active_ &= ~bit;
    }
  }
  [[nodiscard]] constexpr bool active(FaultCode code) const noexcept {
    return (active_ & fault_bit(code)) != 0u;
  }
  [[nodiscard]] constexpr std::uint32_t bits() const noexcept { return active_; }
  [[nodiscard]] constexpr std::uint32_t latched_bits() const noexcept { return latched_; }
  // Occurrences since power-up (saturating): telemetry and the service log.
  [[nodiscard]] constexpr std::uint16_t count(FaultCode code) const noexcept {
    return counters_[static_cast<std::size_t>(code)];
  }
  // True when assist must be zero; false with `reduced` telling whether limp applies.
  [[nodiscard]] constexpr bool zero_assist() const noexcept {
    return (active_ & kZeroAssistMask) != 0u || latched_ != 0u;
  }
  [[nodiscard]] constexpr bool reduced_assist() const noexcept {
    return (active_ & kReducedAssistMask) != 0u;
  }
  // The rider's explicit reset: clears latches and the escalation counts (not the lifetime
  // counters). Detectors re-raise whatever still holds on the next tick.
  constexpr void rider_reset() noexcept {
    active_ &= ~latched_;
    latched_ = 0;
    since_reset_ = {};
  }

 private:
  std::uint32_t active_ = 0;
  std::uint32_t latched_ = 0;
  std::array<std::uint16_t, kFaultCount> counters_{};
  std::array<std::uint8_t, kFaultCount> since_reset_{};
};

// A debounce timer on integer microseconds: true once the condition has held for `ms`.
class HoldTimer {
 public:
  constexpr bool update(bool condition, std::uint32_t dt_us, std::uint32_t ms) noexcept {
    if (!condition) {
      held_us_ = 0;
      return false;
    }
    const std::uint64_t next = std::uint64_t{held_us_} + dt_us;
    held_us_ = next > 0xFFFFFFFFu ? 0xFFFFFFFFu : static_cast<std::uint32_t>(next);
    return held_us_ >= std::uint64_t{ms} * 1000u;
  }
  constexpr void reset() noexcept { held_us_ = 0; }
  [[nodiscard]] constexpr std::uint32_t held_us() const noexcept { return held_us_; }

 private:
  std::uint32_t held_us_ = 0;
};

// A fault with a set delay and a clear delay (kWhenAbsent rule): raised once the condition
// has held for set_ms, cleared once it has been absent for clear_ms.
class Debounced {
 public:
  constexpr bool update(bool condition, std::uint32_t dt_us, std::uint32_t set_ms,
                        std::uint32_t clear_ms) noexcept {
    const bool set = on_.update(condition, dt_us, set_ms);
    const bool cleared = off_.update(!condition, dt_us, clear_ms);
    if (set) state_ = true;
    if (cleared) state_ = false;
    return state_;
  }
  constexpr void reset() noexcept { *this = Debounced{}; }
  [[nodiscard]] constexpr bool state() const noexcept { return state_; }
  [[nodiscard]] constexpr bool pending() const noexcept { return on_.held_us() > 0 && !state_; }

 private:
  HoldTimer on_;
  HoldTimer off_;
  bool state_ = false;
};

// ---------------------------------------------------------------- edge bookkeeping

// Timestamps of the most recent edges of one quadrature or Hall signal, for rates over a
// window of edges. Edges are time-stamped with the tick time (1 ms resolution at 1 kHz; a
// timer capture would only make the timestamps finer). Measuring over a window of edges
// rather than one interval cancels the channel phase and duty errors of a quadrature sensor
// (4 edges = one full cycle of both channels) and the placement errors of the Hall sensors
// (6 sectors = one electrical turn), and spreads the 1-tick quantisation over the window.
class EdgeTracker {
 public:
  static constexpr std::size_t kRing = 16;

  // `delta` edges (signed) happened this tick, at now_us. A direction change restarts the
  // window: a period across a reversal means nothing.
  constexpr void update(std::int32_t delta, std::uint32_t now_us) noexcept {
    if (delta == 0) return;
    const int dir = delta > 0 ? 1 : -1;
    if (dir != direction_) {
      restart();
      direction_ = dir;
    }
    const std::uint32_t n =
        delta > 0 ? static_cast<std::uint32_t>(delta) : 0u - static_cast<std::uint32_t>(delta);
    index_ += n;
    head_ = (head_ + 1) % kRing;
    ring_[head_] = {index_, now_us};
    if (size_ < kRing) ++size_;
  }
  constexpr void restart() noexcept {
    size_ = 0;
    direction_ = 0;
  }
  // Edges and time between the newest edge and the oldest kept one at most `max_edges`
  // edges back. {0, 0} when fewer than two time-stamped edges are known.
  struct Span {
    std::uint32_t edges = 0;
    std::uint32_t time_us = 0;
  };
  [[nodiscard]] constexpr Span span(std::uint32_t max_edges) const noexcept {
    if (size_ < 2) return {};
    const Entry& newest = ring_[head_];
    Span best{};
    for (std::size_t k = 1; k < size_; ++k) {
      const Entry& e = ring_[(head_ + kRing - k) % kRing];
      const std::uint32_t edges = newest.index - e.index;
      if (edges > max_edges && best.edges != 0) break;
      if (newest.time_us == e.time_us) continue;  // same tick: no time between them
      best = {edges, newest.time_us - e.time_us};
      if (edges >= max_edges) break;
    }
    return best;
  }
  [[nodiscard]] constexpr bool any() const noexcept { return size_ > 0; }
  [[nodiscard]] constexpr int direction() const noexcept { return direction_; }
  [[nodiscard]] constexpr std::uint32_t last_edge_us() const noexcept {
    return ring_[head_].time_us;
  }

 private:
  struct Entry {
    std::uint32_t index = 0;
    std::uint32_t time_us = 0;
  };
  std::array<Entry, kRing> ring_{};
  std::size_t head_ = 0;
  std::size_t size_ = 0;
  std::uint32_t index_ = 0;
  int direction_ = 0;
};

// Median of the last three samples: removes a one-sample spike (EMI on the sensor cable)
// at the cost of one tick of delay on a step.
class Median3 {
 public:
  constexpr std::int32_t step(std::int32_t x) noexcept {
    a_ = b_;
    b_ = c_;
    c_ = x;
    if (count_ < 3) ++count_;
    if (count_ < 3) return x;
    const std::int32_t lo = a_ < b_ ? a_ : b_;
    const std::int32_t hi = a_ < b_ ? b_ : a_;
    return c_ < lo ? lo : (c_ > hi ? hi : c_);
  }
  constexpr void reset() noexcept { count_ = 0; }

 private:
  std::int32_t a_ = 0, b_ = 0, c_ = 0;
  int count_ = 0;
};

// Torque-sensor zero in 1/256 count. Start-up: the zero is the MINIMUM reading over the
// learning window, so a foot resting on the pedal at power-on (which only adds torque) cannot
// raise it above the true zero unless it stays for the whole window (TSDZ2 OSF issue 123);
// then the nominal zero is used (deferred) and the running minimum is taken as soon as it
// falls in the plausibility window (the foot lifted, or a dead centre while pedalling).
// A minimum below the window is a faulty or mis-fitted sensor (latched). Afterwards the zero
// follows slow drift (temperature) while the reading has stayed within drift_band of it for
// drift_quiet_ms, at a bounded rate, and never leaves the window.
class ZeroTracker {
 public:
  enum class State : std::uint8_t { kLearning, kLearnt, kDeferred, kImplausible };

  struct Config {
    std::int32_t nominal_counts, min_counts, max_counts;
    std::uint32_t learn_ms;
    std::int32_t drift_band_counts;
    std::uint32_t drift_quiet_ms;
    std::int32_t drift_rate_x256_per_s;
  };

  constexpr void update(std::int32_t counts, std::uint32_t dt_us, const Config& c) noexcept {
    switch (state_) {
      case State::kLearning: {
        min_counts_ = counts < min_counts_ ? counts : min_counts_;
        elapsed_us_ += dt_us;
        if (std::uint64_t{elapsed_us_} >= std::uint64_t{c.learn_ms} * 1000u) {
          if (min_counts_ < c.min_counts && !relearning_) {
            state_ = State::kImplausible;
            zero_x256_ = c.nominal_counts * 256;
          } else if (min_counts_ > c.max_counts || min_counts_ < c.min_counts) {
            state_ = State::kDeferred;
            zero_x256_ = c.nominal_counts * 256;
          } else {
            state_ = State::kLearnt;
            zero_x256_ = min_counts_ * 256;
          }
        }
        break;
      }
      case State::kDeferred:
        // The reading came down into the window: learn again from here, over a whole window
        // (the first sample inside is the top of a falling edge, not the zero). The nominal
        // zero stays in use meanwhile, and assist is not interrupted.
        if (counts <= c.max_counts && counts >= c.min_counts) {
          state_ = State::kLearning;
          relearning_ = true;
          min_counts_ = counts;
          elapsed_us_ = 0;
        }
        break;
      case State::kLearnt: {
        const std::int32_t diff_x256 = counts * 256 - zero_x256_;
        const std::int32_t band_x256 = c.drift_band_counts * 256;
        if (quiet_.update(diff_x256 <= band_x256 && diff_x256 >= -band_x256, dt_us,
                          c.drift_quiet_ms)) {
          // Bounded-rate step; the remainder carries so that slow rates work at any tick.
          rate_acc_ += std::int64_t{c.drift_rate_x256_per_s} * dt_us;
          const std::int64_t step = rate_acc_ / 1000000;
          rate_acc_ -= step * 1000000;
          const std::int64_t move =
              diff_x256 > step ? step : (diff_x256 < -step ? -step : diff_x256);
          std::int64_t z = std::int64_t{zero_x256_} + move;
          const std::int64_t lo = std::int64_t{c.min_counts} * 256;
          const std::int64_t hi = std::int64_t{c.max_counts} * 256;
          z = z < lo ? lo : (z > hi ? hi : z);
          zero_x256_ = static_cast<std::int32_t>(z);
        } else {
          rate_acc_ = 0;
        }
        break;
      }
      case State::kImplausible:
        break;
    }
  }
  constexpr void restart() noexcept { *this = ZeroTracker{}; }
  [[nodiscard]] constexpr State state() const noexcept { return state_; }
  [[nodiscard]] constexpr std::int32_t zero_x256() const noexcept { return zero_x256_; }
  // The power-on window: no zero yet, assist unavailable.
  [[nodiscard]] constexpr bool calibrating() const noexcept {
    return state_ == State::kLearning && !relearning_;
  }
  // Running on the nominal zero (deferred, or re-learning after a deferral).
  [[nodiscard]] constexpr bool deferred() const noexcept {
    return state_ == State::kDeferred || (state_ == State::kLearning && relearning_);
  }

 private:
  State state_ = State::kLearning;
  bool relearning_ = false;
  std::int32_t min_counts_ = 0x7FFFFFFF;
  std::uint32_t elapsed_us_ = 0;
  std::int32_t zero_x256_ = 0;
  HoldTimer quiet_;
  std::int64_t rate_acc_ = 0;
};

// PAS quadrature bookkeeping: direction, the run of consistent edges, stop detection, whole
// crank turns. Integer only; the cores turn its span into a cadence.
// - Backward pedalling: cadence zero (and kBackpedal), never assist (EN 15194 4.2.2).
// - Vibration: a reversal before a run reaches trust_edges is an inconsistent edge pattern
//   (a crank rocking on its bearing play, a shaken bike); such edges never make the run.
// - Trusted from the trust_edges-th consecutive forward edge (2 by default: TSDZ2 OSF starts
//   on the 2nd edge; a single edge can be a bump).
// - Stop: no edge for min(speed cap, max_ms, max(factor × edge period, floor_ms)).
class PasTracker {
 public:
  struct Config {
    std::uint16_t edges_per_rev;
    std::uint8_t trust_edges, rate_edges, stop_period_factor;
    std::uint32_t stop_floor_ms, stop_max_ms;
  };

  constexpr void update(std::int32_t count, std::uint32_t dt_us, std::uint32_t speed_cap_us,
                        const Config& c) noexcept {
    now_us_ += dt_us;
    turn_completed_ = false;
    vibration_event_ = false;
    if (!initialised_) {
      last_count_ = count;
      initialised_ = true;
    }
    const auto delta = static_cast<std::int32_t>(static_cast<std::uint32_t>(count) -
                                                 static_cast<std::uint32_t>(last_count_));
    last_count_ = count;
    net_edges_ += delta;
    if (delta != 0) {
      const int dir = delta > 0 ? 1 : -1;
      if (dir != run_dir_) {
        if (run_dir_ != 0 && run_ < c.trust_edges) vibration_event_ = true;
        run_ = 0;
        run_dir_ = dir;
        turn_edges_ = 0;
      }
      const std::uint32_t n =
          delta > 0 ? static_cast<std::uint32_t>(delta) : 0u - static_cast<std::uint32_t>(delta);
      run_ = run_ + n > 0xFFFFu ? 0xFFFFu : run_ + n;
      tracker_.update(delta, now_us_);
      if (dir > 0) {
        turn_edges_ += n;
        if (turn_edges_ >= c.edges_per_rev) {
          turn_edges_ -= c.edges_per_rev;
          turn_completed_ = true;
        }
      }
    }
    // Stop detection.
    const EdgeTracker::Span s = tracker_.span(c.rate_edges);
    std::uint64_t stop_us = std::uint64_t{c.stop_max_ms} * 1000u;
    if (s.edges != 0) {
      std::uint64_t p = std::uint64_t{s.time_us} * c.stop_period_factor / s.edges;
      const std::uint64_t floor_us = std::uint64_t{c.stop_floor_ms} * 1000u;
      p = p < floor_us ? floor_us : p;
      stop_us = p < stop_us ? p : stop_us;
    }
    stop_us = speed_cap_us < stop_us ? speed_cap_us : stop_us;
    since_us_ = tracker_.any() ? now_us_ - tracker_.last_edge_us() : 0xFFFFFFFFu;
    if (tracker_.any() && since_us_ > stop_us) {
      tracker_.restart();
      run_ = 0;
      run_dir_ = 0;
      turn_edges_ = 0;
    }
    stop_after_us_ = static_cast<std::uint32_t>(stop_us);
  }
  constexpr void restart() noexcept { *this = PasTracker{}; }

  [[nodiscard]] constexpr bool trusted(const Config& c) const noexcept {
    return run_dir_ > 0 && run_ >= c.trust_edges;
  }
  [[nodiscard]] constexpr bool backward() const noexcept { return run_dir_ < 0; }
  [[nodiscard]] constexpr bool moving() const noexcept { return run_dir_ != 0; }
  [[nodiscard]] constexpr EdgeTracker::Span span(const Config& c) const noexcept {
    return tracker_.span(c.rate_edges);
  }
  [[nodiscard]] constexpr std::uint32_t since_edge_us() const noexcept { return since_us_; }
  [[nodiscard]] constexpr std::uint32_t stop_after_us() const noexcept { return stop_after_us_; }
  [[nodiscard]] constexpr bool turn_completed() const noexcept { return turn_completed_; }
  [[nodiscard]] constexpr bool vibration_event() const noexcept { return vibration_event_; }
  [[nodiscard]] constexpr std::int64_t net_edges() const noexcept { return net_edges_; }

 private:
  EdgeTracker tracker_;
  std::uint32_t now_us_ = 0;
  std::int32_t last_count_ = 0;
  bool initialised_ = false;
  std::int64_t net_edges_ = 0;
  std::uint32_t run_ = 0;
  int run_dir_ = 0;
  std::uint32_t turn_edges_ = 0;
  std::uint32_t since_us_ = 0xFFFFFFFFu;
  std::uint32_t stop_after_us_ = 0;
  bool turn_completed_ = false;
  bool vibration_event_ = false;
};

// Wheel edges from Hall sectors or an encoder count. A Hall sector that moves by one is one
// edge (sign = direction); by two or three it skipped a sector (glitch or a missed edge):
// no edge is counted, the tick is flagged implausible and the last good sector stays the
// reference. Hall code 000/111 is invalid.
class WheelEdgeDecoder {
 public:
  struct Result {
    std::int32_t delta = 0;
    bool skipped = false;
    bool invalid = false;
  };
  constexpr Result update(WheelSource source, std::uint8_t hall_sector,
                          std::int32_t encoder_count) noexcept {
    Result r;
    if (source == WheelSource::kEncoder) {
      if (!initialised_) last_encoder_ = encoder_count;
      initialised_ = true;
      r.delta = static_cast<std::int32_t>(static_cast<std::uint32_t>(encoder_count) -
                                          static_cast<std::uint32_t>(last_encoder_));
      last_encoder_ = encoder_count;
      return r;
    }
    if (hall_sector > 5) {
      r.invalid = true;
      return r;
    }
    if (!initialised_ || last_sector_ > 5) {
      last_sector_ = hall_sector;
      initialised_ = true;
      return r;
    }
    const int step = (hall_sector - last_sector_ + 6) % 6;
    if (step == 1 || step == 5) {
      r.delta = step == 1 ? 1 : -1;
      last_sector_ = hall_sector;
    } else if (step != 0) {
      // Keep the last good sector as the reference (a one-sample glitch then costs no edge);
      // the same skipped reading twice in a row is real (a missed edge): resynchronise.
      r.skipped = true;
      if (hall_sector == candidate_) last_sector_ = hall_sector;
      candidate_ = hall_sector;
      return r;
    }
    candidate_ = kNoHallSector;
    return r;
  }

 private:
  std::int32_t last_encoder_ = 0;
  std::uint8_t last_sector_ = kNoHallSector;
  std::uint8_t candidate_ = kNoHallSector;
  bool initialised_ = false;
};

// The integer checks of a parameter set shared by both cores (the cores add their own
// checks of the physical values).
template <class P>
constexpr bool integer_params_valid(const P& p) noexcept {
  if (p.calibration_points < 2 || p.calibration_points > kMaxCalibrationPoints) return false;
  if (p.calibration[0].counts_above_zero != 0) return false;
  for (std::size_t i = 1; i < p.calibration_points; ++i) {
    if (p.calibration[i].counts_above_zero <= p.calibration[i - 1].counts_above_zero) return false;
  }
  if (p.open_below_counts >= p.short_above_counts) return false;
  if (p.zero_min_counts > p.nominal_zero_counts || p.nominal_zero_counts > p.zero_max_counts)
    return false;
  if (p.zero_min_counts < p.open_below_counts) return false;
  if (p.pas_edges_per_rev == 0 || p.pas_trust_edges == 0 || p.pas_rate_edges == 0) return false;
  if (p.pas_rate_edges >= EdgeTracker::kRing || p.wheel_rate_edges >= EdgeTracker::kRing)
    return false;
  if (p.wheel_edges_per_rev == 0 || p.wheel_rate_edges == 0) return false;
  if (p.filter_tau_us > 1000000u) return false;
  if (p.crank_abs_counts_per_rev != 0 && p.crank_abs_zero_counts >= p.crank_abs_counts_per_rev)
    return false;
  return true;
}

// ---------------------------------------------------------------- parameters

// One point of a torque sensor's calibration: ADC counts above the learnt zero → N·m.
template <Numerics N>
struct CalibrationPoint {
  std::int32_t counts_above_zero = 0;
  typename N::Torque torque_nm{};
};

// Defaults: Ho's sensor (0.7–3.3 V ↔ 0–80 N·m, seed-notes 000) supplied at 5 V and read by a
// 12-bit ADC with a 5 V range (819 counts/V), so that a short to the supply (> 3.5 V) reads
// above the sensor's top and is told apart from saturation (see docs/conditioning.md: on a
// 3.3 V ADC they cannot be). A 28" wheel, a 20-pole-pair hub with Halls, a 24-pulse PAS.
template <Numerics N>
struct ConditioningParams {
  using Torque = typename N::Torque;
  using Speed = typename N::Speed;
  using Length = typename N::Length;
  using Ratio = typename N::Ratio;

  // --- Torque sensor: electrical window (counts) ---
  std::uint16_t open_below_counts = 410;    // 0.5 V
  std::uint16_t short_above_counts = 2867;  // 3.5 V
  std::uint32_t electrical_set_ms = 3;      // debounce: 3 ticks out of window
  std::uint32_t electrical_clear_ms = 500;  // back in window this long before assist resumes

  // --- Zero offset ---
  std::int32_t nominal_zero_counts = 573;  // 0.7 V: used while deferred
  std::int32_t zero_min_counts = 491;      // 0.6 V: plausibility window of the learnt zero
  std::int32_t zero_max_counts = 655;      // 0.8 V (a foot resting adds more than this)
  std::uint32_t zero_learn_ms = 200;       // start-up window: zero = its minimum
  // Drift tracking: while not pushing (reading within drift_band of the zero, or no cadence)
  // for drift_quiet_ms, the zero follows the reading at ≤ drift_rate_x256_per_s.
  std::int32_t drift_band_counts = 25;  // ≈ 0.94 N·m
  std::uint32_t drift_quiet_ms = 2000;
  std::int32_t drift_rate_x256_per_s = 512;  // 2 counts/s ≈ 0.075 N·m/s

  // --- Calibration: counts above zero → N·m, increasing, first point {0, 0} ---
  std::array<CalibrationPoint<N>, kMaxCalibrationPoints> calibration{
      {{0, Torque{0.0}}, {1065, Torque{40.0}}, {2129, Torque{80.0}}}};
  std::uint8_t calibration_points = 3;

  // --- Filter: median of 3 (one-sample spikes) then a first-order low-pass ---
  std::uint32_t filter_tau_us = 2000;

  // --- Torque plausibility against the crank ---
  Torque stuck_torque_nm{8.0};         // "pushing": above this
  std::uint32_t no_cadence_ms = 3000;  // torque with no crank motion → zero assist
  Torque stuck_ripple_nm{1.0};         // a rider's torque varies more than this per turn
  std::uint8_t stuck_turns = 3;        // flat over this many whole turns → stuck (latched)

  // --- PAS ---
  std::uint16_t pas_edges_per_rev = 96;  // 24 pulses × 4 quadrature edges
  std::uint8_t pas_trust_edges = 2;      // assist from the 2nd consistent forward edge
  std::uint8_t pas_rate_edges = 4;       // cadence over 4 edges = one quadrature cycle
  std::uint32_t pas_stop_floor_ms = 10;
  std::uint32_t pas_stop_max_ms = 500;
  std::uint8_t pas_stop_period_factor = 2;
  // The stop timeout shortens with speed: at most the time to roll pas_stop_distance_m.
  Length pas_stop_distance_m{0.30};
  std::uint32_t vibration_clear_ms = 1000;

  // --- Wheel ---
  WheelSource wheel_source = WheelSource::kHall;
  std::uint16_t wheel_edges_per_rev = 120;  // 6 sectors × 20 pole pairs (Hall), or encoder ppr
  Length wheel_radius_m{0.35};
  std::uint8_t wheel_rate_edges = 12;  // two electrical turns (tick quantisation ≤ 3 % at 5 m/s)
  std::uint32_t wheel_stop_max_ms = 500;
  std::uint8_t wheel_stop_period_factor = 4;
  Speed max_accel_mps2{15.0};  // faster changes are rejected (≈ 1.5 g)
  // A reading is a jump when it differs from the last by more than
  // max_accel × elapsed + jump_margin + |v|/8 (the eighth covers the tick quantisation of the span).
  Speed jump_margin_mps{0.5};
  std::uint8_t jump_accept_after = 3;  // consistent rejected readings: accept them
  std::uint32_t wheel_lost_ms = 2000;  // pedalling and pushing, no wheel edge
  Torque wheel_lost_torque_nm{10.0};
  std::uint32_t wheel_clear_ms = 1000;
  std::uint32_t hall_invalid_set_ms = 10;
  Ratio limp_scale{0.5};
  // Limp speed bound (docs/faults.md): while the wheel speed is unknown (no wheel signal,
  // wheel_speed_lost, hall_invalid) and the crank turns forward with a trusted cadence, the
  // chain is engaged, so speed ≤ cadence × max_wheel_per_crank × wheel_radius. The limiter is
  // handed that bound so its 25 km/h fade acts conservatively. Wheel turns per crank turn in
  // the LARGEST gear (chainring / smallest sprocket): 44 / 11 = 4 by default.
  Ratio max_wheel_per_crank{4.0};

  // --- Crank angle (docs/conditioning.md "Crank angle": error bounds) ---
  // Between PAS edges, advance the angle from the last edge at the mean period of the last
  // pas_rate_edges edges, never past the next edge (Ho eq (18) applied to the crank).
  bool crank_interpolate = true;
  // Absolute crank sensor: counts per crank turn (0 = not fitted: the angle comes from the PAS
  // edges) and its reading with the right crank at top dead centre.
  std::uint16_t crank_abs_counts_per_rev = 0;
  std::uint16_t crank_abs_zero_counts = 0;

  // --- Fault clearing ---
  std::uint32_t info_clear_ms = 1000;
};

// The stage's output for one tick.
template <Numerics N>
struct ConditionedInput {
  AssistInput<N> input{};            // for the law and the limiter
  std::uint32_t faults = 0;          // FaultCode bits active this tick
  typename N::Ratio assist_scale{};  // 1 full, (0, 1) limp, 0 zero
  bool cadence_trusted = false;      // enough consistent forward edges
  std::int32_t zero_x256 = 0;        // learnt torque zero, 1/256 count
  std::int64_t crank_edges = 0;      // net PAS edges since power-up (crank angle source)
  bool speed_bounded = false;        // wheel_speed_mps is the limp bound, not a measurement
};

}  // namespace ebike::law
