// The control loop: the thin, platform-specific adapter that runs the cores at a fixed rate.
//
// One tick (torque drivetrain): backend.read → input conditioning → active strategy →
// safety limiter → backend.write → deadline monitor → one TelemetryRecord into the ring.
//
// Conventions
// - Threads: the loop owns one thread (start/stop). Everything else in this class is called
//   from management threads and talks to the loop only through atomics and lock-free
//   single-slot mailboxes; nothing here blocks the loop and the loop never waits for them.
// - Tick path: no heap allocation, lock, I/O, logging or exception (tests/daemon proves the
//   allocation part by counting operator new on the loop thread).
// - Timing: absolute deadlines on CLOCK_MONOTONIC (clock_nanosleep TIMER_ABSTIME) on a grid
//   start + k·period. Times are ns (`*_ns`) internally, µs (`*_us`) in configuration.
// - Overrun: a tick whose work ended after its deadline (the next grid point) — which includes
//   a wake-up more than one period late. After one, the next deadline is the next grid point
//   after now (no catch-up burst). After overrun_limit consecutive overruns the loop writes
//   zero torque at once and latches DaemonFault::kDeadlineFault until reset_fault.
// - Hot swap: cycle k runs only the old strategy, cycle k+1 only the new one, reset() first
//   with the last command that reached the motor and the last input. The old instance goes
//   back through the retired slot and is destroyed by the management thread.
// - Numerics: float (flt::SafetyLimiter, step_float) or fixed (fixed::host::to_fixed inputs,
//   fixed::SafetyLimiter, step_fixed). The backend always sees SI doubles.
// - Input conditioning (issue 4, docs/conditioning.md): with conditioning_enabled and a frame
//   that carries raw readings (BackendFrame::has_raw), the loop's numeric's ConditioningStage
//   turns them into the strategy's and the limiter's input, the strategy's command is scaled
//   by the stage's assist_scale before the limiter, and the stage's fault word goes to
//   telemetry and status. Otherwise the frame's SI fields are used as they are.
// - Drivetrain: the backend's (Backend::drivetrain()), fixed at construction; every strategy
//   (initial, fallback, offered) must be of it. CVT tick (seed 002, docs/daemon.md "CVT"):
//   backend.read_cvt → EKF (cvt::Ekf or fixed::cvt::Ekf by the numeric; the backend's
//   drivetrain parameters; LoopConfig::cvt_scheme) → strategy step_cvt → CvtLimiter (safe mode
//   forced on a strategy fault, a deadline fault, an invalid frame and while the fallback runs)
//   → backend.write_cvt → telemetry. The torque limiter and the conditioning stage do not run.
//   Hot swap as above, seeded with the CVT command that last reached the motors and the last
//   CvtInput. The CVT fallback (the daemon's CvtSafeStrategy) runs under the limiter's safe
//   mode: MG2 0 and MG1 ramping to the speed that holds the crank still, until a new strategy
//   is swapped in.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "ebike/assistd/backend.hpp"
#include "ebike/assistd/strategy.hpp"
#include "ebike/assistd/telemetry.hpp"
#include "ebike/cvt/ekf.hpp"
#include "ebike/cvt/limiter.hpp"
#include "ebike/fixed/conditioning/stage.hpp"
#include "ebike/fixed/cvt/ekf.hpp"
#include "ebike/fixed/cvt/limiter.hpp"
#include "ebike/fixed/safety_limiter.hpp"
#include "ebike/float/conditioning/stage.hpp"
#include "ebike/float/safety_limiter.hpp"
#include "ebike/law/safety.hpp"

namespace ebike::assistd {

[[nodiscard]] std::string_view to_string(cvt::Discretisation scheme) noexcept;
// "explicit_euler", "implicit_euler", "tustin", "zoh".
[[nodiscard]] std::optional<cvt::Discretisation> parse_scheme(std::string_view text) noexcept;

struct LoopConfig {
  std::uint32_t period_us = 1000;  // 1 kHz
  Numeric numeric = Numeric::kFixed;
  std::uint32_t overrun_limit = 3;         // consecutive overruns before the deadline fault
  bool sched_fifo = true;                  // try SCHED_FIFO (warn and run SCHED_OTHER if refused)
  int rt_priority = 50;                    // SCHED_FIFO priority, 1..99
  bool lock_memory = true;                 // try mlockall(MCL_CURRENT | MCL_FUTURE)
  std::uint8_t assist_level = 2;           // initial level, 0..kMaxAssistLevel
  std::size_t telemetry_capacity = 16384;  // records, power of two
  law::LimiterParams<flt::Numerics> limiter{};  // converted to Q formats for the fixed core
  bool conditioning_enabled = false;            // conditioning.enabled
  law::ConditioningParams<flt::Numerics> conditioning{};  // converted for the fixed core
  // CVT drivetrain only. The EKF's discretisation ([cvt.estimator] scheme; the fixed filter
  // has no matrix exponential: zoh is float only) and the CVT limiter's parameters (its drivetrain and dt_s are
  // replaced by the backend's drivetrain and the loop period).
  cvt::Discretisation cvt_scheme = cvt::Discretisation::kExplicitEuler;
  cvt::CvtLimiterParams cvt_limiter{};
  // Called once on the loop thread before the first tick and once after the last (never on the
  // tick path). Tests use them to mark the thread; production leaves them empty.
  std::function<void()> on_thread_start;
  std::function<void()> on_thread_exit;
};

// Wake-up latency histogram: 1 µs buckets up to kBuckets µs, plus one overflow bucket.
// Single writer (the loop), any number of readers; relaxed atomics (a summary may be a tick
// stale, never torn per counter).
class LatencyHistogram {
 public:
  static constexpr std::size_t kBuckets = 2048;

  struct Summary {
    std::uint64_t count = 0;
    std::int64_t p50_ns = 0;  // upper edge of the bucket holding the percentile
    std::int64_t p99_ns = 0;
    std::int64_t max_ns = 0;
    double mean_ns = 0.0;
  };

  void record(std::int64_t latency_ns) noexcept;
  [[nodiscard]] Summary summary() const noexcept;

 private:
  std::array<std::atomic<std::uint64_t>, kBuckets + 1> buckets_{};
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::int64_t> sum_ns_{0};
  std::atomic<std::int64_t> max_ns_{0};
};

enum class SwapReason : std::uint8_t { kRequest = 0, kFallback = 1 };

// One strategy change, recorded by the loop at the cycle the new strategy first ran.
struct SwapEvent {
  std::uint64_t cycle = 0;       // first cycle of the new strategy
  std::uint32_t generation = 0;  // its generation
  SwapReason reason = SwapReason::kRequest;
  std::int64_t cost_ns = 0;  // time the loop spent on the swap (take + reset + retire)
};

// The CVT stages of the last tick (LoopStatus::cvt; all zero on the torque drivetrain).
struct CvtLoopStatus {
  cvt::Discretisation scheme = cvt::Discretisation::kExplicitEuler;
  std::uint8_t estimator_mode = 0;  // cvt::EstimatorMode
  bool estimate_valid = false;
  std::uint32_t estimator_fault_bits = 0;      // cvt::ekf_fault bits of the last step
  std::uint32_t estimator_latched_faults = 0;  // since start (or the last lap restart)
  double cyclist_torque_nm = 0.0;
  double crank_speed_rad_s = 0.0;
  double bike_speed_mps = 0.0;
  double gradient_rad = 0.0;
  double mg1_speed_rad_s = 0.0;            // estimated
  double mg1_speed_target_rad_s = 0.0;     // reached the motors
  double mg1_speed_requested_rad_s = 0.0;  // the strategy's
  double mg2_torque_nm = 0.0;              // reached the motors
  double mg2_torque_requested_nm = 0.0;    // the strategy's
  bool safe_mode = false;                  // the limiter's safe mode (forced or latched)
  double freewheel_mg1_rad_s = 0.0;        // the safe-mode MG1 target
  double mg1_torque_cap_nm = 0.0;          // reached the motors (0 after stop(): MG1 free)
  Mg1CapState mg1_torque_cap_state = Mg1CapState::kNotCvt;
};

// Everything status needs, read from the loop's atomics (management thread).
struct LoopStatus {
  bool running = false;
  Numeric numeric = Numeric::kFixed;
  Drivetrain drivetrain = Drivetrain::kTorque;
  std::uint32_t period_us = 0;
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;           // ticks that ended after their deadline
  std::uint64_t skipped_deadlines = 0;  // grid points dropped when realigning after overruns
  std::uint32_t consecutive_overruns = 0;
  std::int64_t max_work_ns = 0;  // longest tick (wake-up to end of work): the loop's own cost
  std::uint64_t swaps = 0;
  std::uint64_t last_swap_cycle = 0;
  std::int64_t last_swap_cost_ns = 0;
  std::int64_t max_swap_cost_ns = 0;
  std::uint32_t generation = 0;
  std::uint64_t strategy_faults = 0;
  std::uint64_t last_strategy_fault_cycle = 0;
  bool fallback_active = false;
  bool deadline_fault = false;
  std::uint64_t deadline_fault_cycle = 0;
  std::uint32_t daemon_fault_bits = 0;   // DaemonFault bits of the last tick
  std::uint32_t limiter_fault_bits = 0;  // law::SafetyFault (CVT: cvt::CvtLimiterFault) bits
  bool conditioning_enabled = false;
  std::uint32_t conditioning_fault_bits = 0;  // law::FaultCode bits of the last tick
  // Occurrences per law::FaultCode since start (indexed by code; survive reset_fault).
  std::array<std::uint16_t, law::kFaultCount> conditioning_fault_counts{};
  bool limiter_latched = false;
  std::uint8_t limiter_state = 0;  // law::LimiterState (CVT: 1 safe mode, 0 not)
  std::uint8_t assist_level = 0;
  double motor_torque_nm = 0.0;         // last torque written to the backend (CVT: MG2)
  std::uint64_t telemetry_dropped = 0;  // records the ring had no room for
  std::uint64_t fault_resets = 0;
  LatencyHistogram::Summary wake_latency{};
  std::vector<std::string> warnings;  // real-time set-up refused (SCHED_FIFO, mlockall)
  CvtLoopStatus cvt{};
};

class ControlLoop {
 public:
  // The fallback (default: noassist) is created by the caller at start-up so that switching
  // to it on a strategy fault needs nothing from the heap. Both strategies must be of
  // config.numeric and of the backend's drivetrain. The backend outlives the loop.
  ControlLoop(LoopConfig config, Backend& backend, std::unique_ptr<Strategy> initial,
              std::unique_ptr<Strategy> fallback);
  ~ControlLoop();  // stops the loop
  ControlLoop(const ControlLoop&) = delete;
  ControlLoop& operator=(const ControlLoop&) = delete;

  // Starts the loop thread (real-time set-up is tried here; refusals become warnings()).
  void start();
  // Stops at the next tick, writes zero torque, joins. Idempotent.
  void stop();

  // --- Management side (one management thread at a time; the daemon serialises them) ---

  // Hands a new strategy to the loop; it takes it at its next cycle boundary. Returns the
  // strategy back (non-null) when the mailbox still holds an earlier one, or when its numeric
  // or its drivetrain is not the loop's.
  std::unique_ptr<Strategy> offer(std::unique_ptr<Strategy> strategy);
  [[nodiscard]] bool swap_pending() const noexcept;
  // Takes back a strategy the loop has not taken yet (nullptr when it already has).
  std::unique_ptr<Strategy> withdraw() noexcept;
  // Destroys the instances the loop has handed back (off the loop thread). Returns how many.
  std::size_t collect_retired();
  // Pops the swap events recorded since the last call.
  std::vector<SwapEvent> take_swap_events();

  void set_assist_level(std::uint8_t level) noexcept;
  // Asks the loop to clear its faults at the next tick (limiter rider_reset, deadline and
  // strategy fault latches). Returns a ticket; fault_reset_done(ticket) says when it happened.
  std::uint64_t request_fault_reset() noexcept;
  [[nodiscard]] bool fault_reset_done(std::uint64_t ticket) const noexcept;

  // The running strategy; valid until the next collect_retired() (which the management thread
  // serialises with its own reads). Never null once constructed.
  [[nodiscard]] const Strategy* active_strategy() const noexcept;
  [[nodiscard]] const Strategy& fallback_strategy() const noexcept { return *fallback_; }

  [[nodiscard]] LoopStatus status() const;
  [[nodiscard]] std::uint64_t cycles() const noexcept {
    return cycles_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] bool running() const noexcept { return running_.load(std::memory_order_acquire); }
  [[nodiscard]] const LoopConfig& config() const noexcept { return config_; }
  [[nodiscard]] Drivetrain drivetrain() const noexcept { return drivetrain_; }
  // The ring the telemetry hub drains (one consumer).
  [[nodiscard]] SpscRing<TelemetryRecord>& telemetry() noexcept { return telemetry_; }

  // Test hook: adds this many ns of busy work to every tick (after the write), to force
  // overruns without a misbehaving strategy. 0 = off. Any thread.
  void set_extra_tick_work_ns(std::int64_t ns) noexcept {
    extra_work_ns_.store(ns, std::memory_order_relaxed);
  }

 private:
  struct ChainOut {
    double strategy_torque_nm = 0.0;
    double motor_torque_nm = 0.0;
    std::uint32_t limiter_faults = 0;
    bool latched = false;
    std::uint8_t state = 0;
    bool strategy_fault = false;
  };

  // The CVT stages of one tick.
  struct CvtOut {
    cvt::Command requested{};
    cvt::Command written{};
    cvt::Estimate estimate{};  // as the strategy saw it (fixed: converted back to SI)
    std::uint32_t limiter_faults = 0;
    double freewheel_mg1_rad_s = 0.0;
    double mg1_max_torque_nm = 0.0;  // the limiter's normal-mode cap (its own word, as double)
    bool safe_mode = false;
    bool stop_window = false;
    bool latched = false;
    bool strategy_fault = false;
  };

  void run() noexcept;
  void setup_realtime_thread();
  void tick(std::int64_t deadline_ns, std::int64_t wake_ns) noexcept;
  void handle_requests() noexcept;
  void take_pending() noexcept;
  void switch_to_fallback() noexcept;
  bool retire(Strategy* old) noexcept;
  // scale: the conditioning stage's assist scale, applied to the strategy's command before
  // the limiter (nullptr: conditioning off, the command goes to the limiter unchanged).
  ChainOut run_float(const law::AssistInput<flt::Numerics>& in, bool step_strategy,
                     const double* scale) noexcept;
  ChainOut run_fixed(const law::AssistInput<fixed::Numerics>& in, bool step_strategy,
                     const fixed::Numerics::Ratio* scale) noexcept;
  [[nodiscard]] StrategyStatus reset_with_seed(Strategy& strategy, double command_nm) noexcept;
  void tick_cvt(std::int64_t latency_ns, std::int64_t wake_ns) noexcept;
  CvtOut run_cvt_float(const CvtFrame& frame, std::uint8_t level, bool step_strategy,
                       bool force_safe) noexcept;
  CvtOut run_cvt_fixed(const CvtFrame& frame, std::uint8_t level, bool step_strategy,
                       bool force_safe) noexcept;
  // Writes the drive-free command: MG2 0 and MG1 free (torque cap 0), the MG1 target held (the
  // deadline fault's and stop's immediate command; the following ticks' safe mode ramps MG1).
  void write_cvt_hold() noexcept;

  LoopConfig config_;
  Backend& backend_;
  Drivetrain drivetrain_;
  cvt::DrivetrainParams cvt_params_;
  std::unique_ptr<Strategy> fallback_;
  flt::SafetyLimiter float_limiter_;
  fixed::SafetyLimiter fixed_limiter_;
  flt::ConditioningStage float_conditioning_;
  fixed::ConditioningStage fixed_conditioning_;
  std::int64_t period_ns_;
  double dt_s_;
  // CVT stages (constructed on every loop; stepped only on the CVT drivetrain).
  cvt::Ekf float_ekf_;
  fixed::cvt::Ekf fixed_ekf_;
  cvt::CvtLimiter float_cvt_limiter_;
  fixed::cvt::CvtLimiter fixed_cvt_limiter_;
  fixed::cvt::Duration dt_fixed_s_;
  std::vector<std::string> warnings_;

  // Loop-thread state (only the loop touches these while it runs).
  Strategy* active_ = nullptr;  // owned unless == fallback_.get()
  Strategy* parked_ = nullptr;  // a faulted strategy waiting for the retired slot
  law::AssistSeed<flt::Numerics> seed_float_{};
  law::AssistSeed<fixed::Numerics> seed_fixed_{};
  std::uint64_t cycle_ = 0;
  std::uint32_t generation_ = 0;
  std::uint32_t consecutive_ = 0;
  bool deadline_fault_ = false;
  bool strategy_fault_latched_ = false;
  std::uint64_t reset_seen_ = 0;
  std::uint32_t last_conditioning_bits_ = 0;  // the counters below were read for this word
  std::array<std::uint16_t, law::kFaultCount> conditioning_counts_now_{};
  // CVT loop-thread state: the last estimates, seeds (last input + the command that reached
  // the motors) and the last command written.
  cvt::Estimate est_float_{};
  fixed::cvt::Estimate est_fixed_{};
  pluginhost::CvtSeedFloat cvt_seed_float_{};
  pluginhost::CvtSeedFixed cvt_seed_fixed_{};
  cvt::Command cvt_written_{};
  bool cvt_overridden_ = false;       // last tick's motor command was not the strategy's
  bool cvt_measurement_gap_ = false;  // last tick had no fresh measurement
  // Ticks of safe mode after the estimator restarted (a gap or a lap): its cold start converges
  // in about 0.1 s at speed (docs/cvt-estimator.md), and is invalid for its first 50 samples.
  static constexpr std::uint32_t kCvtSettleTicks = 100;
  std::uint32_t cvt_settle_ticks_ = 0;

  // Mailboxes (lock-free single slots).
  std::atomic<Strategy*> pending_{nullptr};
  std::atomic<Strategy*> retired_{nullptr};
  std::atomic<const Strategy*> active_published_{nullptr};
  SpscRing<SwapEvent> swap_events_{64};
  SpscRing<TelemetryRecord> telemetry_;

  // Requests and published state (atomics).
  std::atomic<bool> stop_{false};
  std::atomic<bool> running_{false};
  std::atomic<std::uint8_t> assist_level_;
  std::atomic<std::uint64_t> reset_requested_{0};
  std::atomic<std::uint64_t> reset_done_{0};
  std::atomic<std::int64_t> extra_work_ns_{0};
  std::atomic<std::uint64_t> cycles_{0};
  std::atomic<std::uint64_t> overruns_{0};
  std::atomic<std::uint64_t> skipped_{0};
  std::atomic<std::uint32_t> consecutive_published_{0};
  std::atomic<std::int64_t> max_work_ns_{0};
  std::atomic<std::uint64_t> swaps_{0};
  std::atomic<std::uint64_t> last_swap_cycle_{0};
  std::atomic<std::int64_t> last_swap_cost_ns_{0};
  std::atomic<std::int64_t> max_swap_cost_ns_{0};
  std::atomic<std::uint32_t> generation_published_{0};
  std::atomic<std::uint64_t> strategy_faults_{0};
  std::atomic<std::uint64_t> last_strategy_fault_cycle_{0};
  std::atomic<bool> fallback_active_{false};
  std::atomic<bool> deadline_fault_published_{false};
  std::atomic<std::uint64_t> deadline_fault_cycle_{0};
  std::atomic<std::uint32_t> daemon_bits_{0};
  std::atomic<std::uint32_t> limiter_bits_{0};
  std::atomic<std::uint32_t> conditioning_bits_{0};
  std::array<std::atomic<std::uint16_t>, law::kFaultCount> conditioning_counts_{};
  std::atomic<bool> limiter_latched_{false};
  std::atomic<std::uint8_t> limiter_state_{0};
  std::atomic<double> motor_torque_nm_{0.0};
  std::atomic<std::uint64_t> fault_resets_{0};
  // CVT published state (CvtLoopStatus).
  std::atomic<std::uint8_t> est_mode_{0};
  std::atomic<bool> est_valid_{false};
  std::atomic<std::uint32_t> est_faults_{0};
  std::atomic<std::uint32_t> est_latched_{0};
  std::atomic<double> est_torque_nm_{0.0};
  std::atomic<double> est_crank_rad_s_{0.0};
  std::atomic<double> est_bike_mps_{0.0};
  std::atomic<double> est_gradient_rad_{0.0};
  std::atomic<double> est_mg1_rad_s_{0.0};
  std::atomic<double> mg1_target_rad_s_{0.0};
  std::atomic<double> mg1_requested_rad_s_{0.0};
  std::atomic<double> mg2_requested_nm_{0.0};
  std::atomic<bool> cvt_safe_mode_{false};
  std::atomic<double> freewheel_mg1_rad_s_{0.0};
  // The MG1 cap and its state in ONE word, so that status never pairs one tick's cap with
  // another's state: low 32 bits the cap as a float's bits (status is for people: 24 bits of
  // mantissa, <= 6e-8 relative), high 32 bits the Mg1CapState code. Lock-free on every target
  // the daemon runs on (64-bit atomics), no allocation on the tick.
  std::atomic<std::uint64_t> mg1_cap_word_{0};
  LatencyHistogram latency_{};

  std::thread thread_;
};

}  // namespace ebike::assistd
