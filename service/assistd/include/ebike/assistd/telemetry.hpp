// Per-tick telemetry records and the lock-free single-producer/single-consumer ring that
// carries them off the control thread.
//
// Conventions
// - Producer: the control thread, one push per tick, never blocks: when the ring is full the
//   record is dropped and the dropped counter incremented.
// - fault_bits: the limiter's law::SafetyFault bits (bits 0..9 conditions, 16..24 faults) or'ed
//   with the daemon's own DaemonFault bits (bits 26..31, below), so one word tells the story.
// - CVT drivetrain (a cvt backend): the torque-named fields carry the CVT's nearest meaning —
//   pedal_torque_nm the estimated rider torque, cadence_rad_s the estimated crank speed,
//   wheel_speed_mps the estimated bike speed, strategy_torque_nm / motor_torque_nm the MG2
//   torque requested / commanded, limiter_state the CVT limiter's safe mode (1) or not (0),
//   fault_bits the daemon bits only — and the cvt_* / est_* fields below are filled (all zero
//   on the torque drivetrain). Estimator mode as ebike::cvt::EstimatorMode, estimator faults as
//   ebike::cvt::ekf_fault, CVT limiter bits as ebike::cvt::CvtLimiterFault.
// - Consumer: one management thread (the telemetry hub), which fans records out to socket
//   subscribers and the CSV log.
// - Capacity is a power of two fixed at construction (the buffer is allocated then, never on
//   the control thread).
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>

namespace ebike::assistd {

// = law::kFaultCount (static_assert in control_loop.cpp). A literal here: this header is
// also used by the control socket library, which does not depend on the law interface.
inline constexpr std::size_t kConditioningFaultCount = 14;

// What the MG1 torque cap of a CVT tick means (TelemetryRecord::cvt_mg1_torque_cap_state,
// status "cvt.mg1_torque_cap_state"), so that a reader need not know the limiter's parameters:
// the number alone cannot tell "MG1 free" (0) from a small safe cap, nor the normal mode's
// mg1_max_torque_nm from a cap that is still rising. docs/daemon.md "Telemetry".
enum class Mg1CapState : std::uint8_t {
  kNotCvt = 0,    // a torque-drivetrain record (the cap field is 0 and means nothing)
  kFull = 1,      // normal mode: mg1_max_torque_nm, MG1 capped only by its own limit
  kRising = 2,    // normal mode, below mg1_max_torque_nm: rising after a safe mode
  kStop = 3,      // safe mode, a stop brake applied (any entry): max(base cap, brake torque)
  kSafe = 4,      // safe mode, no stop brake applied: P_safe / |w_fw| (the max at standstill)
  kFree = 5,      // cap <= 0: MG1 torque-free (no plausible estimate, bad config, stop / deadline)
  kUncapped = 6,  // >= cvt::kMg1TorqueNoCapNm: a command that never passed the limiter
};

constexpr const char* mg1_cap_state_name(Mg1CapState s) noexcept {
  switch (s) {
    case Mg1CapState::kNotCvt:
      return "not_cvt";
    case Mg1CapState::kFull:
      return "full";
    case Mg1CapState::kRising:
      return "rising";
    case Mg1CapState::kStop:
      return "stop";
    case Mg1CapState::kSafe:
      return "safe";
    case Mg1CapState::kFree:
      return "free";
    case Mg1CapState::kUncapped:
      return "uncapped";
  }
  return "unknown";
}

struct TelemetryRecord {
  std::uint64_t cycle = 0;
  std::uint64_t time_us = 0;         // monotonic time of the tick's wake-up
  std::int64_t wake_latency_ns = 0;  // actual wake-up − deadline
  double pedal_torque_nm = 0.0;
  double cadence_rad_s = 0.0;
  double wheel_speed_mps = 0.0;
  double strategy_torque_nm = 0.0;        // what the strategy asked for
  double motor_torque_nm = 0.0;           // what the limiter let through
  std::uint32_t fault_bits = 0;           // law::SafetyFault bits | daemon fault bits
  std::uint32_t strategy_generation = 0;  // increments at every swap
  std::uint8_t limiter_state = 0;         // law::LimiterState
  std::uint8_t assist_level = 0;
  std::uint32_t conditioning_faults = 0;  // law::FaultCode bits (0 with conditioning off)
  // Occurrences of each law::FaultCode since the daemon started (FaultBook::count, saturating
  // at 65535; indexed by code; all zero with conditioning off).
  std::array<std::uint16_t, kConditioningFaultCount> conditioning_fault_counts{};
  // CVT drivetrain (zero on the torque drivetrain).
  double cvt_mg1_speed_target_rad_s = 0.0;     // MG1 target that reached the motors
  double cvt_mg1_speed_requested_rad_s = 0.0;  // what the strategy asked for
  double cvt_mg2_torque_nm = 0.0;              // MG2 target that reached the motors
  double cvt_mg2_torque_requested_nm = 0.0;    // what the strategy asked for
  double est_cyclist_torque_nm = 0.0;          // estimated instantaneous rider torque
  double est_bike_speed_mps = 0.0;
  double est_gradient_rad = 0.0;  // equivalent gradient, positive uphill
  std::uint32_t est_fault_bits = 0;
  std::uint32_t cvt_limiter_faults = 0;
  std::uint8_t est_mode = 0;  // 0 standstill, 1 constant torque, 2 sine
  bool est_valid = false;
  // The MG1 torque cap that reached the motors (Command::mg1_torque_limit_nm, N·m at the MG1
  // shaft) and what it means.
  double cvt_mg1_torque_cap_nm = 0.0;
  Mg1CapState cvt_mg1_torque_cap_state = Mg1CapState::kNotCvt;
  bool cvt = false;  // this record is of a CVT loop
};

// The daemon's fault and condition bits, in the top bits of TelemetryRecord::fault_bits (the
// limiter's SafetyFault bits stop at 24). Latched ones stay set until reset_fault.
enum class DaemonFault : std::uint32_t {
  kNone = 0,
  kOverrun = 1u << 26,         // this tick's work ended after its deadline (condition)
  kBackendInvalid = 1u << 27,  // the backend had no fresh data: zero torque (condition)
  kFallbackActive = 1u << 28,  // running the fallback strategy after a strategy fault (condition)
  kStrategyFault = 1u << 29,   // a strategy faulted (kFault, NaN, inf, out of range); latched
  kDeadlineFault = 1u << 30,   // N consecutive overruns: zero torque; latched
};

constexpr std::uint32_t to_bits(DaemonFault f) noexcept { return static_cast<std::uint32_t>(f); }
inline constexpr std::uint32_t kDaemonFaultMask = 0xFC000000u;

template <class T>
class SpscRing {
 public:
  explicit SpscRing(std::size_t capacity_pow2)
      : mask_(capacity_pow2 - 1), buffer_(std::make_unique<T[]>(capacity_pow2)) {}

  // Producer only. False (and dropped() + 1) when full.
  bool push(const T& value) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    const std::size_t tail = tail_.load(std::memory_order_acquire);
    if (head - tail > mask_) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    buffer_[head & mask_] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  // Consumer only.
  bool pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    const std::size_t head = head_.load(std::memory_order_acquire);
    if (tail == head) return false;
    out = buffer_[tail & mask_];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  [[nodiscard]] std::uint64_t dropped() const noexcept {
    return dropped_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::size_t capacity() const noexcept { return mask_ + 1; }

 private:
  const std::size_t mask_;
  std::unique_ptr<T[]> buffer_;
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
  alignas(64) std::atomic<std::uint64_t> dropped_{0};
};

}  // namespace ebike::assistd
