#include "ebike/assistd/control_loop.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <stdexcept>

#include "ebike/fixed/host/conditioning_convert.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/fixed/host/cvt_ekf_convert.hpp"
#include "ebike/fixed/host/cvt_limiter_convert.hpp"
#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/host/limiter_convert.hpp"
#include "ebike/pluginhost/abi_convert.hpp"

namespace ebike::assistd {

namespace {

constexpr std::int64_t kNsPerS = 1'000'000'000;

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

void sleep_until_ns(std::int64_t deadline_ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerS);
  // EINTR: a signal woke us early; sleep again towards the same absolute deadline.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void busy_wait_ns(std::int64_t ns) noexcept {
  const std::int64_t until = monotonic_ns() + ns;
  while (monotonic_ns() < until) {
  }
}

void store_max(std::atomic<std::int64_t>& target, std::int64_t value) noexcept {
  // Single writer: a plain load/compare/store is enough.
  if (value > target.load(std::memory_order_relaxed))
    target.store(value, std::memory_order_relaxed);
}

cvt::EkfConfig ekf_config(const cvt::DrivetrainParams& drivetrain, cvt::Discretisation scheme,
                          double dt_s) noexcept {
  cvt::EkfConfig c;
  c.drivetrain = drivetrain;
  c.scheme = scheme;
  c.dt_nominal_s = dt_s;
  return c;
}

cvt::CvtLimiterParams cvt_limiter_params(cvt::CvtLimiterParams p,
                                         const cvt::DrivetrainParams& drivetrain,
                                         double dt_s) noexcept {
  p.drivetrain = drivetrain;
  p.dt_s = dt_s;
  return p;
}

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif

}  // namespace

std::string_view to_string(Numeric numeric) noexcept {
  return numeric == Numeric::kFixed ? "fixed" : "float";
}

std::optional<Numeric> parse_numeric(std::string_view text) noexcept {
  if (text == "float") return Numeric::kFloat;
  if (text == "fixed") return Numeric::kFixed;
  return std::nullopt;
}

std::string_view to_string(Drivetrain drivetrain) noexcept {
  return drivetrain == Drivetrain::kCvt ? "cvt" : "torque";
}

std::string_view to_string(cvt::Discretisation scheme) noexcept {
  switch (scheme) {
    case cvt::Discretisation::kZoh:
      return "zoh";
    case cvt::Discretisation::kExplicitEuler:
      return "explicit_euler";
    case cvt::Discretisation::kImplicitEuler:
      return "implicit_euler";
    case cvt::Discretisation::kTustin:
      return "tustin";
  }
  return "unknown";
}

std::optional<cvt::Discretisation> parse_scheme(std::string_view text) noexcept {
  if (text == "zoh") return cvt::Discretisation::kZoh;
  if (text == "explicit_euler") return cvt::Discretisation::kExplicitEuler;
  if (text == "implicit_euler") return cvt::Discretisation::kImplicitEuler;
  if (text == "tustin") return cvt::Discretisation::kTustin;
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// LatencyHistogram

void LatencyHistogram::record(std::int64_t latency_ns) noexcept {
  const std::int64_t clamped = latency_ns < 0 ? 0 : latency_ns;
  const auto bucket = static_cast<std::size_t>(clamped / 1000);
  auto& slot = buckets_[bucket < kBuckets ? bucket : kBuckets];
  // Single writer: load + store instead of a locked read-modify-write.
  slot.store(slot.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  count_.store(count_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  sum_ns_.store(sum_ns_.load(std::memory_order_relaxed) + clamped, std::memory_order_relaxed);
  store_max(max_ns_, clamped);
}

LatencyHistogram::Summary LatencyHistogram::summary() const noexcept {
  Summary s;
  std::array<std::uint64_t, kBuckets + 1> copy{};
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < copy.size(); ++i) {
    copy[i] = buckets_[i].load(std::memory_order_relaxed);
    total += copy[i];
  }
  s.count = total;
  s.max_ns = max_ns_.load(std::memory_order_relaxed);
  const std::uint64_t n = count_.load(std::memory_order_relaxed);
  s.mean_ns = n == 0 ? 0.0
                     : static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) /
                           static_cast<double>(n);
  if (total == 0) return s;
  auto percentile = [&](std::uint64_t per_mille) {
    const std::uint64_t rank = (total * per_mille + 999) / 1000;  // 1-based rank, rounded up
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < copy.size(); ++i) {
      seen += copy[i];
      if (seen >= rank) {
        // The overflow bucket has no upper edge: report the maximum.
        return i == kBuckets ? s.max_ns : static_cast<std::int64_t>(i + 1) * 1000;
      }
    }
    return s.max_ns;
  };
  s.p50_ns = std::min(percentile(500), s.max_ns);
  s.p99_ns = std::min(percentile(990), s.max_ns);
  return s;
}

static_assert(kConditioningFaultCount == law::kFaultCount,
              "TelemetryRecord's counter array must hold every law::FaultCode");

// ---------------------------------------------------------------------------------------------
// ControlLoop: construction and management side

ControlLoop::ControlLoop(LoopConfig config, Backend& backend, std::unique_ptr<Strategy> initial,
                         std::unique_ptr<Strategy> fallback)
    : config_(std::move(config)),
      backend_(backend),
      drivetrain_(backend.drivetrain()),
      cvt_params_(backend.cvt_drivetrain()),
      fallback_(std::move(fallback)),
      float_limiter_(config_.limiter),
      fixed_limiter_(fixed::host::to_fixed(config_.limiter)),
      float_conditioning_(config_.conditioning),
      fixed_conditioning_(fixed::host::to_fixed(config_.conditioning)),
      period_ns_(static_cast<std::int64_t>(config_.period_us) * 1000),
      dt_s_(static_cast<double>(config_.period_us) * 1e-6),
      float_ekf_(ekf_config(cvt_params_, config_.cvt_scheme, dt_s_)),
      fixed_ekf_(fixed::host::to_fixed(ekf_config(cvt_params_, config_.cvt_scheme, dt_s_))),
      float_cvt_limiter_(cvt_limiter_params(config_.cvt_limiter, cvt_params_, dt_s_)),
      fixed_cvt_limiter_(
          fixed::host::to_fixed(cvt_limiter_params(config_.cvt_limiter, cvt_params_, dt_s_))),
      dt_fixed_s_(fixed::from_double<fixed::cvt::Duration>(dt_s_)),
      telemetry_(config_.telemetry_capacity),
      assist_level_(config_.assist_level) {
  if (config_.period_us == 0) throw std::invalid_argument("loop.period_us must be > 0");
  if (config_.overrun_limit == 0) throw std::invalid_argument("loop.overrun_limit must be > 0");
  if (config_.telemetry_capacity == 0 ||
      (config_.telemetry_capacity & (config_.telemetry_capacity - 1)) != 0)
    throw std::invalid_argument("telemetry.ring_capacity must be a power of two");
  if (config_.assist_level > law::kMaxAssistLevel)
    throw std::invalid_argument("assist_level must be 0..5");
  if (!fallback_) throw std::invalid_argument("a fallback strategy is required");
  if (fallback_->numeric() != config_.numeric)
    throw std::invalid_argument("fallback strategy numeric differs from the loop's");
  if (initial && initial->numeric() != config_.numeric)
    throw std::invalid_argument("initial strategy numeric differs from the loop's");
  if (fallback_->drivetrain() != drivetrain_)
    throw std::invalid_argument(
        "fallback strategy drives the " + std::string(to_string(fallback_->drivetrain())) +
        " drivetrain, the backend the " + std::string(to_string(drivetrain_)));
  if (initial && initial->drivetrain() != drivetrain_)
    throw std::invalid_argument(
        "initial strategy drives the " + std::string(to_string(initial->drivetrain())) +
        " drivetrain, the backend the " + std::string(to_string(drivetrain_)));
  if (drivetrain_ == Drivetrain::kCvt && config_.numeric == Numeric::kFixed &&
      config_.cvt_scheme == cvt::Discretisation::kZoh && !fixed::cvt::kZohIsExact)
    throw std::invalid_argument(
        "cvt.estimator.scheme: this build's fixed estimator has no matrix exponential (zoh)");
  // Start on the fallback when no strategy is given: the rider gets no assist, never garbage.
  active_ = initial ? initial.release() : fallback_.get();
  active_published_.store(active_, std::memory_order_release);
  fallback_active_.store(active_ == fallback_.get(), std::memory_order_relaxed);
  seed_float_.last_input.dt_s = dt_s_;
  seed_fixed_.last_input = fixed::host::to_fixed(seed_float_.last_input);
  cvt_seed_float_.last_input.dt_s = dt_s_;
  cvt_seed_fixed_.last_input.dt_s = dt_fixed_s_;
  static_cast<void>(reset_with_seed(*active_, 0.0));
}

ControlLoop::~ControlLoop() {
  stop();
  delete pending_.exchange(nullptr);
  delete retired_.exchange(nullptr);
  if (parked_ != fallback_.get()) delete parked_;
  if (active_ != fallback_.get()) delete active_;
}

void ControlLoop::start() {
  if (thread_.joinable()) return;
  warnings_.clear();
  if (config_.lock_memory) {
    if (kAddressSanitizer) {
      // ASan maps terabytes of shadow memory: locking it all is neither possible nor useful.
      warnings_.emplace_back(
          "mlockall skipped: AddressSanitizer build (page faults may add latency)");
    } else if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
      warnings_.emplace_back(std::string("mlockall(MCL_CURRENT|MCL_FUTURE) refused (") +
                             std::strerror(errno) +
                             "): page faults may add latency; grant LimitMEMLOCK or CAP_IPC_LOCK");
    }
  }
  stop_.store(false, std::memory_order_relaxed);
  running_.store(true, std::memory_order_release);
  thread_ = std::thread([this] { run(); });
  setup_realtime_thread();
}

void ControlLoop::setup_realtime_thread() {
  pthread_setname_np(thread_.native_handle(), "assistd-loop");
  if (!config_.sched_fifo) return;
  sched_param param{};
  param.sched_priority = config_.rt_priority;
  const int rc = pthread_setschedparam(thread_.native_handle(), SCHED_FIFO, &param);
  if (rc != 0) {
    warnings_.emplace_back(
        std::string("SCHED_FIFO priority ") + std::to_string(config_.rt_priority) + " refused (" +
        std::strerror(rc) +
        "): the loop runs as an ordinary thread; grant LimitRTPRIO or CAP_SYS_NICE");
  }
}

void ControlLoop::stop() {
  if (!thread_.joinable()) return;
  stop_.store(true, std::memory_order_release);
  thread_.join();
  running_.store(false, std::memory_order_release);
}

std::unique_ptr<Strategy> ControlLoop::offer(std::unique_ptr<Strategy> strategy) {
  if (!strategy || strategy->numeric() != config_.numeric || strategy->drivetrain() != drivetrain_)
    return strategy;
  Strategy* expected = nullptr;
  if (!pending_.compare_exchange_strong(expected, strategy.get(), std::memory_order_acq_rel))
    return strategy;
  static_cast<void>(strategy.release());
  return nullptr;
}

bool ControlLoop::swap_pending() const noexcept {
  return pending_.load(std::memory_order_acquire) != nullptr;
}

std::unique_ptr<Strategy> ControlLoop::withdraw() noexcept {
  return std::unique_ptr<Strategy>(pending_.exchange(nullptr, std::memory_order_acq_rel));
}

std::size_t ControlLoop::collect_retired() {
  Strategy* old = retired_.exchange(nullptr, std::memory_order_acq_rel);
  if (old == nullptr) return 0;
  delete old;
  return 1;
}

std::vector<SwapEvent> ControlLoop::take_swap_events() {
  std::vector<SwapEvent> events;
  SwapEvent e;
  while (swap_events_.pop(e)) events.push_back(e);
  return events;
}

void ControlLoop::set_assist_level(std::uint8_t level) noexcept {
  assist_level_.store(level > law::kMaxAssistLevel ? law::kMaxAssistLevel : level,
                      std::memory_order_relaxed);
}

std::uint64_t ControlLoop::request_fault_reset() noexcept {
  return reset_requested_.fetch_add(1, std::memory_order_acq_rel) + 1;
}

bool ControlLoop::fault_reset_done(std::uint64_t ticket) const noexcept {
  return reset_done_.load(std::memory_order_acquire) >= ticket;
}

const Strategy* ControlLoop::active_strategy() const noexcept {
  return active_published_.load(std::memory_order_acquire);
}

LoopStatus ControlLoop::status() const {
  LoopStatus s;
  s.running = running();
  s.numeric = config_.numeric;
  s.drivetrain = drivetrain_;
  s.period_us = config_.period_us;
  s.cycles = cycles_.load(std::memory_order_relaxed);
  s.overruns = overruns_.load(std::memory_order_relaxed);
  s.skipped_deadlines = skipped_.load(std::memory_order_relaxed);
  s.consecutive_overruns = consecutive_published_.load(std::memory_order_relaxed);
  s.max_work_ns = max_work_ns_.load(std::memory_order_relaxed);
  s.swaps = swaps_.load(std::memory_order_relaxed);
  s.last_swap_cycle = last_swap_cycle_.load(std::memory_order_relaxed);
  s.last_swap_cost_ns = last_swap_cost_ns_.load(std::memory_order_relaxed);
  s.max_swap_cost_ns = max_swap_cost_ns_.load(std::memory_order_relaxed);
  s.generation = generation_published_.load(std::memory_order_relaxed);
  s.strategy_faults = strategy_faults_.load(std::memory_order_relaxed);
  s.last_strategy_fault_cycle = last_strategy_fault_cycle_.load(std::memory_order_relaxed);
  s.fallback_active = fallback_active_.load(std::memory_order_relaxed);
  s.deadline_fault = deadline_fault_published_.load(std::memory_order_relaxed);
  s.deadline_fault_cycle = deadline_fault_cycle_.load(std::memory_order_relaxed);
  s.daemon_fault_bits = daemon_bits_.load(std::memory_order_relaxed);
  s.limiter_fault_bits = limiter_bits_.load(std::memory_order_relaxed);
  s.conditioning_enabled = config_.conditioning_enabled;
  s.conditioning_fault_bits = conditioning_bits_.load(std::memory_order_relaxed);
  for (std::size_t i = 0; i < law::kFaultCount; ++i)
    s.conditioning_fault_counts[i] = conditioning_counts_[i].load(std::memory_order_relaxed);
  s.limiter_latched = limiter_latched_.load(std::memory_order_relaxed);
  s.limiter_state = limiter_state_.load(std::memory_order_relaxed);
  s.assist_level = assist_level_.load(std::memory_order_relaxed);
  s.motor_torque_nm = motor_torque_nm_.load(std::memory_order_relaxed);
  s.telemetry_dropped = telemetry_.dropped();
  s.fault_resets = fault_resets_.load(std::memory_order_relaxed);
  s.wake_latency = latency_.summary();
  s.warnings = warnings_;
  if (drivetrain_ == Drivetrain::kCvt) {
    CvtLoopStatus& c = s.cvt;
    c.scheme = config_.cvt_scheme;
    c.estimator_mode = est_mode_.load(std::memory_order_relaxed);
    c.estimate_valid = est_valid_.load(std::memory_order_relaxed);
    c.estimator_fault_bits = est_faults_.load(std::memory_order_relaxed);
    c.estimator_latched_faults = est_latched_.load(std::memory_order_relaxed);
    c.cyclist_torque_nm = est_torque_nm_.load(std::memory_order_relaxed);
    c.crank_speed_rad_s = est_crank_rad_s_.load(std::memory_order_relaxed);
    c.bike_speed_mps = est_bike_mps_.load(std::memory_order_relaxed);
    c.gradient_rad = est_gradient_rad_.load(std::memory_order_relaxed);
    c.mg1_speed_rad_s = est_mg1_rad_s_.load(std::memory_order_relaxed);
    c.mg1_speed_target_rad_s = mg1_target_rad_s_.load(std::memory_order_relaxed);
    c.mg1_speed_requested_rad_s = mg1_requested_rad_s_.load(std::memory_order_relaxed);
    c.mg2_torque_nm = s.motor_torque_nm;
    c.mg2_torque_requested_nm = mg2_requested_nm_.load(std::memory_order_relaxed);
    c.safe_mode = cvt_safe_mode_.load(std::memory_order_relaxed);
    c.freewheel_mg1_rad_s = freewheel_mg1_rad_s_.load(std::memory_order_relaxed);
    const std::uint64_t cap_word = mg1_cap_word_.load(std::memory_order_relaxed);
    c.mg1_torque_cap_nm = static_cast<double>(
        std::bit_cast<float>(static_cast<std::uint32_t>(cap_word & 0xFFFF'FFFFu)));
    c.mg1_torque_cap_state = static_cast<Mg1CapState>(cap_word >> 32);
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// ControlLoop: the loop thread

void ControlLoop::run() noexcept {
  if (config_.on_thread_start) config_.on_thread_start();
  // The grid starts one period from now: the first wake-up is an ordinary one.
  std::int64_t deadline_ns = monotonic_ns() + period_ns_;
  while (!stop_.load(std::memory_order_acquire)) {
    sleep_until_ns(deadline_ns);
    const std::int64_t wake_ns = monotonic_ns();
    tick(deadline_ns, wake_ns);

    // Deadline monitor. This tick's deadline is the next grid point.
    const std::int64_t next_ns = deadline_ns + period_ns_;
    const std::int64_t end_ns = monotonic_ns();
    store_max(max_work_ns_, end_ns - wake_ns);
    if (end_ns >= next_ns) {
      overruns_.store(overruns_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
      ++consecutive_;
      if (consecutive_ >= config_.overrun_limit && !deadline_fault_) {
        // Zero torque now, not at the next tick: the loop is already late.
        if (drivetrain_ == Drivetrain::kCvt)
          write_cvt_hold();
        else
          backend_.write(0.0);
        motor_torque_nm_.store(0.0, std::memory_order_relaxed);
        deadline_fault_ = true;
        deadline_fault_cycle_.store(cycle_ - 1,
                                    std::memory_order_relaxed);  // tick() has counted it
        deadline_fault_published_.store(true, std::memory_order_relaxed);
      }
      // Realign: the next grid point after now, skipping the ones already past (no burst).
      // behind ≥ 1 grid points after this tick's wake-up are already past: none gets a tick.
      const std::int64_t behind = (end_ns - deadline_ns) / period_ns_;
      skipped_.store(skipped_.load(std::memory_order_relaxed) + static_cast<std::uint64_t>(behind),
                     std::memory_order_relaxed);
      deadline_ns += (behind + 1) * period_ns_;
    } else {
      consecutive_ = 0;
      deadline_ns = next_ns;
    }
    consecutive_published_.store(consecutive_, std::memory_order_relaxed);
  }
  if (drivetrain_ == Drivetrain::kCvt)
    write_cvt_hold();
  else
    backend_.write(0.0);
  motor_torque_nm_.store(0.0, std::memory_order_relaxed);
  if (config_.on_thread_exit) config_.on_thread_exit();
}

StrategyStatus ControlLoop::reset_with_seed(Strategy& strategy, double command_nm) noexcept {
  if (drivetrain_ == Drivetrain::kCvt) {
    // Bumpless: the seeds hold the command that last reached the motors and the last input
    // (command_nm is the torque drivetrain's).
    return config_.numeric == Numeric::kFixed ? strategy.reset_cvt_fixed(cvt_seed_fixed_)
                                              : strategy.reset_cvt_float(cvt_seed_float_);
  }
  if (config_.numeric == Numeric::kFixed) {
    law::AssistSeed<fixed::Numerics> seed = seed_fixed_;
    seed.last_command.motor_torque_nm = fixed::from_double<fixed::Numerics::Torque>(command_nm);
    return strategy.reset_fixed(seed);
  }
  law::AssistSeed<flt::Numerics> seed = seed_float_;
  seed.last_command.motor_torque_nm = command_nm;
  return strategy.reset_float(seed);
}

bool ControlLoop::retire(Strategy* old) noexcept {
  if (old == nullptr || old == fallback_.get()) return true;
  Strategy* expected = nullptr;
  return retired_.compare_exchange_strong(expected, old, std::memory_order_acq_rel);
}

void ControlLoop::handle_requests() noexcept {
  const std::uint64_t requested = reset_requested_.load(std::memory_order_acquire);
  if (requested != reset_seen_) {
    reset_seen_ = requested;
    float_limiter_.rider_reset();
    fixed_limiter_.rider_reset();
    float_conditioning_.rider_reset();
    fixed_conditioning_.rider_reset();
    float_cvt_limiter_.reset();
    fixed_cvt_limiter_.reset();
    deadline_fault_ = false;
    strategy_fault_latched_ = false;
    consecutive_ = 0;
    deadline_fault_published_.store(false, std::memory_order_relaxed);
    fault_resets_.store(fault_resets_.load(std::memory_order_relaxed) + 1,
                        std::memory_order_relaxed);
    reset_done_.store(requested, std::memory_order_release);
  }
  // A faulted strategy waiting for the retired slot.
  if (parked_ != nullptr && retire(parked_)) parked_ = nullptr;
}

void ControlLoop::take_pending() noexcept {
  if (pending_.load(std::memory_order_acquire) == nullptr) return;
  const std::int64_t start_ns = monotonic_ns();
  // Only swap when the old instance has somewhere to go (the management thread empties the
  // retired slot); otherwise try again next cycle. The fallback is never retired.
  if (active_ != fallback_.get() && retired_.load(std::memory_order_acquire) != nullptr) return;
  if (parked_ != nullptr) return;
  Strategy* incoming = pending_.exchange(nullptr, std::memory_order_acq_rel);
  if (incoming == nullptr) return;
  const double last_nm = motor_torque_nm_.load(std::memory_order_relaxed);
  const StrategyStatus reset_status = reset_with_seed(*incoming, last_nm);
  Strategy* old = active_;
  active_ = incoming;
  static_cast<void>(retire(old));  // cannot fail: the slot was checked empty above
  ++generation_;
  active_published_.store(active_, std::memory_order_release);
  generation_published_.store(generation_, std::memory_order_relaxed);
  fallback_active_.store(false, std::memory_order_relaxed);
  swaps_.store(swaps_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  last_swap_cycle_.store(cycle_, std::memory_order_relaxed);
  const std::int64_t cost_ns = monotonic_ns() - start_ns;
  last_swap_cost_ns_.store(cost_ns, std::memory_order_relaxed);
  store_max(max_swap_cost_ns_, cost_ns);
  swap_events_.push(SwapEvent{cycle_, generation_, SwapReason::kRequest, cost_ns});
  if (reset_status == StrategyStatus::kFault) {
    // A strategy that cannot even be seeded never runs: the fallback takes this cycle.
    strategy_faults_.store(strategy_faults_.load(std::memory_order_relaxed) + 1,
                           std::memory_order_relaxed);
    last_strategy_fault_cycle_.store(cycle_, std::memory_order_relaxed);
    strategy_fault_latched_ = true;
    switch_to_fallback();
  }
}

void ControlLoop::switch_to_fallback() noexcept {
  if (active_ == fallback_.get()) return;
  static_cast<void>(reset_with_seed(*fallback_, 0.0));
  Strategy* old = active_;
  active_ = fallback_.get();
  if (!retire(old)) parked_ = old;  // the retired slot is busy: hand it back later
  ++generation_;
  active_published_.store(active_, std::memory_order_release);
  generation_published_.store(generation_, std::memory_order_relaxed);
  fallback_active_.store(true, std::memory_order_relaxed);
  swaps_.store(swaps_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  last_swap_cycle_.store(cycle_ + 1, std::memory_order_relaxed);
  swap_events_.push(SwapEvent{cycle_ + 1, generation_, SwapReason::kFallback, 0});
}

ControlLoop::ChainOut ControlLoop::run_float(const law::AssistInput<flt::Numerics>& in,
                                             bool step_strategy, const double* scale) noexcept {
  ChainOut out;
  law::AssistCommand<flt::Numerics> cmd{};
  if (step_strategy && active_->step_float(in, cmd) == StrategyStatus::kFault) {
    out.strategy_fault = true;
    cmd.motor_torque_nm = 0.0;
  }
  out.strategy_torque_nm = cmd.motor_torque_nm;
  // Before the limiter: its slew smooths limp and zero-assist on and off. A command the
  // limiter rejects (NaN, ±inf, beyond max_command_nm) goes to it unscaled: a zero scale must
  // not hide a strategy fault.
  if (scale != nullptr && std::isfinite(cmd.motor_torque_nm) &&
      std::fabs(cmd.motor_torque_nm) <= float_limiter_.params().max_command_nm)
    cmd.motor_torque_nm *= *scale;
  const bool bad_before =
      law::any_of(float_limiter_.latched_faults(), law::SafetyFault::kBadCommand);
  const law::LimitedCommand<flt::Numerics> limited = float_limiter_.step(in, cmd);
  // The limiter latches kBadCommand for NaN, ±inf and out-of-range torque: a new one is the
  // strategy's fault.
  if (!bad_before && law::any_of(limited.faults, law::SafetyFault::kBadCommand))
    out.strategy_fault = true;
  out.motor_torque_nm = limited.motor_torque_nm;
  out.limiter_faults = law::to_bits(limited.faults);
  out.latched = limited.latched;
  out.state = static_cast<std::uint8_t>(limited.state);
  seed_float_.last_input = in;
  return out;
}

ControlLoop::ChainOut ControlLoop::run_fixed(const law::AssistInput<fixed::Numerics>& in,
                                             bool step_strategy,
                                             const fixed::Numerics::Ratio* scale) noexcept {
  ChainOut out;
  law::AssistCommand<fixed::Numerics> cmd{};
  if (step_strategy && active_->step_fixed(in, cmd) == StrategyStatus::kFault) {
    out.strategy_fault = true;
    cmd.motor_torque_nm = fixed::Numerics::Torque::zero();
  }
  out.strategy_torque_nm = cmd.motor_torque_nm.to_double();
  if (scale != nullptr && fixed::abs(cmd.motor_torque_nm) <= fixed_limiter_.params().max_command_nm)
    cmd.motor_torque_nm = fixed::mul<fixed::Numerics::Torque>(cmd.motor_torque_nm, *scale);
  const bool bad_before =
      law::any_of(fixed_limiter_.latched_faults(), law::SafetyFault::kBadCommand);
  const law::LimitedCommand<fixed::Numerics> limited = fixed_limiter_.step(in, cmd);
  if (!bad_before && law::any_of(limited.faults, law::SafetyFault::kBadCommand))
    out.strategy_fault = true;
  out.motor_torque_nm = limited.motor_torque_nm.to_double();
  out.limiter_faults = law::to_bits(limited.faults);
  out.latched = limited.latched;
  out.state = static_cast<std::uint8_t>(limited.state);
  seed_fixed_.last_input = in;
  return out;
}

void ControlLoop::tick(std::int64_t deadline_ns, std::int64_t wake_ns) noexcept {
  const std::int64_t latency_ns = wake_ns - deadline_ns;
  latency_.record(latency_ns);
  handle_requests();
  take_pending();  // cycle boundary: this cycle runs only the strategy taken here
  if (drivetrain_ == Drivetrain::kCvt) {
    tick_cvt(latency_ns, wake_ns);
    return;
  }

  BackendFrame frame;
  backend_.read(frame);
  // No estimator on the torque drivetrain: the sensors are the law's input (the CVT tick,
  // tick_cvt, runs the EKF).

  const std::uint8_t level = assist_level_.load(std::memory_order_relaxed);
  law::AssistInput<flt::Numerics> in{};
  in.pedal_torque_nm = frame.pedal_torque_nm;
  in.crank_angle = frame.crank_angle_rad;
  in.cadence_rad_s = frame.cadence_rad_s;
  in.wheel_speed_mps = frame.wheel_speed_mps;
  in.dt_s = dt_s_;  // nominal tick: the laws and the limiter integrate with the grid period
  in.assist_level = level;
  in.brake = frame.brake;
  in.walk = frame.walk;

  // Input conditioning: the raw readings replace the frame's SI fields (in the loop's numeric).
  const bool conditioned = config_.conditioning_enabled && frame.has_raw && frame.valid;
  law::AssistInput<fixed::Numerics> in_fixed{};
  double scale_float = 1.0;
  fixed::Numerics::Ratio scale_fixed = fixed::Numerics::Ratio::one();
  std::uint32_t conditioning_bits = 0;
  if (conditioned) {
    law::RawSensorInput raw = frame.raw;
    raw.dt_us = config_.period_us;  // nominal tick, as in.dt_s
    raw.assist_level = level;       // the daemon owns the level
    if (config_.numeric == Numeric::kFixed) {
      const law::ConditionedInput<fixed::Numerics> c = fixed_conditioning_.step(raw);
      in_fixed = c.input;
      scale_fixed = c.assist_scale;
      conditioning_bits = c.faults;
      // SI copy for telemetry and the seed.
      in.pedal_torque_nm = c.input.pedal_torque_nm.to_double();
      in.crank_angle = c.input.crank_angle.to_radians();
      in.cadence_rad_s = c.input.cadence_rad_s.to_double();
      in.wheel_speed_mps = c.input.wheel_speed_mps.to_double();
    } else {
      const law::ConditionedInput<flt::Numerics> c = float_conditioning_.step(raw);
      in = c.input;
      scale_float = c.assist_scale;
      conditioning_bits = c.faults;
    }
    in.dt_s = dt_s_;
    in.assist_level = level;
    // Counters: a count only moves on a rising edge, which changes the fault word, so they
    // are re-read (and published) only when the word changes.
    if (conditioning_bits != last_conditioning_bits_) {
      last_conditioning_bits_ = conditioning_bits;
      const law::FaultBook& book = config_.numeric == Numeric::kFixed
                                       ? fixed_conditioning_.faults()
                                       : float_conditioning_.faults();
      for (std::size_t i = 0; i < law::kFaultCount; ++i) {
        conditioning_counts_now_[i] = book.count(static_cast<law::FaultCode>(i));
        conditioning_counts_[i].store(conditioning_counts_now_[i], std::memory_order_relaxed);
      }
    }
  } else if (config_.numeric == Numeric::kFixed) {
    in_fixed = fixed::host::to_fixed(in);
  }

  std::uint32_t daemon_bits = 0;
  ChainOut out;
  if (!frame.valid) {
    // No fresh data: zero torque; the limiter restarts from zero when data returns.
    daemon_bits |= to_bits(DaemonFault::kBackendInvalid);
    float_limiter_.seed(0.0);
    fixed_limiter_.seed(fixed::Numerics::Torque::zero());
  } else {
    // After a deadline fault the strategy is not stepped (it may be what is slow); the
    // limiter still runs so its pedalling and distance state stay current.
    const bool step_strategy = !deadline_fault_;
    out = config_.numeric == Numeric::kFixed
              ? run_fixed(in_fixed, step_strategy, conditioned ? &scale_fixed : nullptr)
              : run_float(in, step_strategy, conditioned ? &scale_float : nullptr);
  }
  if (out.strategy_fault) {
    strategy_faults_.store(strategy_faults_.load(std::memory_order_relaxed) + 1,
                           std::memory_order_relaxed);
    last_strategy_fault_cycle_.store(cycle_, std::memory_order_relaxed);
    strategy_fault_latched_ = true;
  }
  double motor_nm = out.motor_torque_nm;
  if (out.strategy_fault || deadline_fault_ || !frame.valid || !std::isfinite(motor_nm)) {
    motor_nm = 0.0;
    float_limiter_.seed(0.0);
    fixed_limiter_.seed(fixed::Numerics::Torque::zero());
  }
  backend_.write(motor_nm);
  motor_torque_nm_.store(motor_nm, std::memory_order_relaxed);

  const std::int64_t extra_ns = extra_work_ns_.load(std::memory_order_relaxed);
  if (extra_ns > 0) busy_wait_ns(extra_ns);

  const std::uint32_t ran_generation = generation_;
  if (out.strategy_fault) switch_to_fallback();  // from the next cycle on
  if (strategy_fault_latched_) daemon_bits |= to_bits(DaemonFault::kStrategyFault);
  if (deadline_fault_) daemon_bits |= to_bits(DaemonFault::kDeadlineFault);
  if (active_ == fallback_.get() && strategy_fault_latched_)
    daemon_bits |= to_bits(DaemonFault::kFallbackActive);
  // An overrun is only known after the work: the previous tick's kOverrun bit is reported here.
  if (consecutive_ > 0) daemon_bits |= to_bits(DaemonFault::kOverrun);

  TelemetryRecord rec;
  rec.cycle = cycle_;
  rec.time_us = static_cast<std::uint64_t>(wake_ns / 1000);
  rec.wake_latency_ns = latency_ns;
  rec.pedal_torque_nm = in.pedal_torque_nm;  // the frame's, or the conditioned input
  rec.cadence_rad_s = in.cadence_rad_s;
  rec.wheel_speed_mps = in.wheel_speed_mps;
  rec.strategy_torque_nm = out.strategy_torque_nm;
  rec.motor_torque_nm = motor_nm;
  rec.fault_bits = out.limiter_faults | daemon_bits;
  rec.strategy_generation = ran_generation;  // a fallback switch above counts from next cycle
  rec.limiter_state = out.state;
  rec.assist_level = level;
  rec.conditioning_faults = conditioning_bits;
  rec.conditioning_fault_counts = conditioning_counts_now_;
  telemetry_.push(rec);

  daemon_bits_.store(daemon_bits, std::memory_order_relaxed);
  limiter_bits_.store(out.limiter_faults, std::memory_order_relaxed);
  conditioning_bits_.store(conditioning_bits, std::memory_order_relaxed);
  limiter_latched_.store(out.latched, std::memory_order_relaxed);
  limiter_state_.store(out.state, std::memory_order_relaxed);
  ++cycle_;
  cycles_.store(cycle_, std::memory_order_release);
}

// ---------------------------------------------------------------------------------------------
// ControlLoop: the CVT drivetrain's tick

namespace {

// What the cap that reaches the motors means (Mg1CapState, telemetry.hpp). Decided on the
// written value first: whatever mode the limiter was in, 0 is MG1 free.
Mg1CapState classify_mg1_cap(double cap_nm, double max_nm, bool safe_mode,
                             bool stop_window) noexcept {
  if (!(cap_nm > 0.0)) return Mg1CapState::kFree;
  if (cap_nm >= cvt::kMg1TorqueNoCapNm) return Mg1CapState::kUncapped;
  if (safe_mode) return stop_window ? Mg1CapState::kStop : Mg1CapState::kSafe;
  return cap_nm < max_nm ? Mg1CapState::kRising : Mg1CapState::kFull;
}

// The status word of mg1_cap_word_ (control_loop.hpp): the cap's float bits and the state.
static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "the tick must not take a lock");
std::uint64_t pack_mg1_cap(double cap_nm, Mg1CapState state) noexcept {
  const auto bits = std::bit_cast<std::uint32_t>(static_cast<float>(cap_nm));
  return (static_cast<std::uint64_t>(state) << 32) | bits;
}

}  // namespace

void ControlLoop::write_cvt_hold() noexcept {
  // Drive-free: MG2 off and MG1 free (torque cap 0), so neither motor can drive the wheel
  // whatever the rider does; the MG1 target is kept for when the cap is raised again.
  cvt_written_.mg2_torque_target_nm = 0.0;
  cvt_written_.mg1_torque_limit_nm = 0.0;
  backend_.write_cvt(cvt_written_);
  // Status shows what the motors now have (telemetry has no record of this write: it is not a
  // tick).
  mg1_cap_word_.store(pack_mg1_cap(0.0, Mg1CapState::kFree), std::memory_order_relaxed);
}

ControlLoop::CvtOut ControlLoop::run_cvt_float(const CvtFrame& frame, std::uint8_t level,
                                               bool step_strategy, bool force_safe) noexcept {
  CvtOut out;
  // No fresh measurement: the estimate is held (the limiter's safe mode needs its wheel speed).
  if (frame.valid) est_float_ = float_ekf_.step(frame.measurement);
  pluginhost::CvtInputFloat in;
  in.estimate = est_float_;
  // The estimator's unwrapped crank angle into [0, 2π), as cvt_io.hpp promises every strategy.
  in.estimate.crank_angle_rad = pluginhost::abi::wrap_turn_rad(est_float_.crank_angle_rad);
  in.dt_s = dt_s_;
  in.assist_level = level;
  in.brake = frame.brake;
  cvt::Command cmd{};
  if (step_strategy && active_->step_cvt_float(in, cmd) == StrategyStatus::kFault) {
    out.strategy_fault = true;
    cmd = cvt::Command{};
  }
  out.requested = cmd;
  cvt::CvtLimiterInput li;
  li.command = cmd;
  li.estimate = est_float_;
  li.assist_level = level;
  li.brake = frame.brake;
  li.force_safe = force_safe || out.strategy_fault;
  out.written = float_cvt_limiter_.step(li);
  const cvt::CvtLimiterStatus& st = float_cvt_limiter_.status();
  // A non-finite or far out-of-range command is the strategy's fault, as kBadCommand on the
  // torque drivetrain (the limiter also latches it).
  if (st.bad_command) out.strategy_fault = true;
  out.estimate = est_float_;
  out.limiter_faults = st.fault_bits;
  out.safe_mode = st.safe_mode;
  out.latched = float_cvt_limiter_.latched();
  out.freewheel_mg1_rad_s = st.freewheel_mg1_rad_s;
  out.stop_window = st.stop_window;
  out.mg1_max_torque_nm = float_cvt_limiter_.params().mg1_max_torque_nm;
  if (frame.valid) cvt_seed_float_.last_input = in;
  cvt_seed_float_.last_command = out.written;
  return out;
}

ControlLoop::CvtOut ControlLoop::run_cvt_fixed(const CvtFrame& frame, std::uint8_t level,
                                               bool step_strategy, bool force_safe) noexcept {
  CvtOut out;
  if (frame.valid) {
    // The backend's SI measurement into Q formats; NaN / out-of-range channels are marked
    // invalid for the filter (cvt_ekf_convert.hpp), as the float filter rejects them.
    const fixed::host::FixedEkfInput m = fixed::host::to_fixed_ekf_input(frame.measurement);
    est_fixed_ = fixed_ekf_.step(m.m, m.invalid);
  }
  pluginhost::CvtInputFixed in;
  in.estimate = est_fixed_;  // the fixed estimate's crank angle is already one turn
  in.dt_s = dt_fixed_s_;
  in.assist_level = level;
  in.brake = frame.brake;
  fixed::cvt::Command cmd{};
  if (step_strategy && active_->step_cvt_fixed(in, cmd) == StrategyStatus::kFault) {
    out.strategy_fault = true;
    cmd = fixed::cvt::Command{};
  }
  out.requested = fixed::host::to_double(cmd);
  fixed::cvt::CvtLimiterInput li;
  li.command = cmd;
  li.estimate = est_fixed_;
  li.assist_level = level;
  li.brake = frame.brake;
  li.force_safe = force_safe || out.strategy_fault;
  const fixed::cvt::Command limited = fixed_cvt_limiter_.step(li);
  const fixed::cvt::CvtLimiterStatus& st = fixed_cvt_limiter_.status();
  if (st.bad_command) out.strategy_fault = true;
  out.written = fixed::host::to_double(limited);  // with the MG1 torque cap
  out.estimate = fixed::host::to_double(est_fixed_);
  out.limiter_faults = st.fault_bits;
  out.safe_mode = st.safe_mode;
  out.latched = fixed_cvt_limiter_.latched();
  out.freewheel_mg1_rad_s = st.freewheel_mg1_rad_s.to_double();
  out.stop_window = st.stop_window;
  out.mg1_max_torque_nm = fixed_cvt_limiter_.params().mg1_max_torque_nm.to_double();
  if (frame.valid) cvt_seed_fixed_.last_input = in;
  cvt_seed_fixed_.last_command = limited;
  return out;
}

void ControlLoop::tick_cvt(std::int64_t latency_ns, std::int64_t wake_ns) noexcept {
  CvtFrame frame;
  backend_.read_cvt(frame);
  if (frame.restarted || (frame.valid && cvt_measurement_gap_)) {
    // The backend's state jumped (a new simulator lap), or the measurements stopped for a while
    // and the bike moved on unobserved (the filter was not stepped: its angles could alias on
    // the next sample): the filter starts again from this sample. Until it has re-converged
    // the limiter stays in safe mode and the strategy is re-seeded every tick (below), so that
    // the strategy resumes from the estimate of the bike as it is, not as it was.
    float_ekf_.reset();
    fixed_ekf_.reset();
    cvt_settle_ticks_ = kCvtSettleTicks;
  }
  cvt_measurement_gap_ = !frame.valid;
  const std::uint8_t level = assist_level_.load(std::memory_order_relaxed);

  std::uint32_t daemon_bits = 0;
  if (!frame.valid) daemon_bits |= to_bits(DaemonFault::kBackendInvalid);
  // After a deadline fault the strategy is not stepped (it may be what is slow); without fresh
  // data there is nothing to step it on. Both, and the fallback, run the limiter's safe mode.
  bool step_strategy = frame.valid && !deadline_fault_;
  bool force_safe =
      !frame.valid || deadline_fault_ || active_ == fallback_.get() || cvt_settle_ticks_ > 0;
  // While the strategy's command did not reach the motors (not stepped, or overridden by the
  // limiter's safe mode) the motors went their own way and the strategy's internal state (its
  // crank target, its MG1 hold) went stale: it is re-seeded from what reached the motors before
  // it steps again, as after a swap, so that leaving safe mode is bumpless.
  bool reseed_fault = false;
  if (step_strategy && cvt_overridden_ && active_ != fallback_.get()) {
    reseed_fault = reset_with_seed(*active_, 0.0) == StrategyStatus::kFault;
    step_strategy = !reseed_fault;
    force_safe = force_safe || reseed_fault;
  }
  CvtOut out = config_.numeric == Numeric::kFixed
                   ? run_cvt_fixed(frame, level, step_strategy, force_safe)
                   : run_cvt_float(frame, level, step_strategy, force_safe);
  out.strategy_fault = out.strategy_fault || reseed_fault;
  cvt_overridden_ = !step_strategy || out.safe_mode;
  // The settling lasts kCvtSettleTicks valid samples, and longer while the re-started filter's
  // estimate is not yet valid.
  if (frame.valid && cvt_settle_ticks_ > 0 && (out.estimate.valid || cvt_settle_ticks_ > 1))
    --cvt_settle_ticks_;
  if (out.strategy_fault) {
    strategy_faults_.store(strategy_faults_.load(std::memory_order_relaxed) + 1,
                           std::memory_order_relaxed);
    last_strategy_fault_cycle_.store(cycle_, std::memory_order_relaxed);
    strategy_fault_latched_ = true;
  }
  cvt::Command written = out.written;
  // The limiter's output is finite and bounded by construction; this is the last guard before
  // the motors (MG1 held, MG2 off).
  if (!std::isfinite(written.mg1_speed_target_rad_s))
    written.mg1_speed_target_rad_s = cvt_written_.mg1_speed_target_rad_s;
  if (!std::isfinite(written.mg2_torque_target_nm)) written.mg2_torque_target_nm = 0.0;
  if (!std::isfinite(written.mg1_torque_limit_nm)) written.mg1_torque_limit_nm = 0.0;
  const Mg1CapState cap_state = classify_mg1_cap(written.mg1_torque_limit_nm, out.mg1_max_torque_nm,
                                                 out.safe_mode, out.stop_window);
  backend_.write_cvt(written);
  cvt_written_ = written;
  motor_torque_nm_.store(written.mg2_torque_target_nm, std::memory_order_relaxed);

  const std::int64_t extra_ns = extra_work_ns_.load(std::memory_order_relaxed);
  if (extra_ns > 0) busy_wait_ns(extra_ns);

  const std::uint32_t ran_generation = generation_;
  if (out.strategy_fault) switch_to_fallback();  // from the next cycle on
  if (strategy_fault_latched_) daemon_bits |= to_bits(DaemonFault::kStrategyFault);
  if (deadline_fault_) daemon_bits |= to_bits(DaemonFault::kDeadlineFault);
  if (active_ == fallback_.get() && strategy_fault_latched_)
    daemon_bits |= to_bits(DaemonFault::kFallbackActive);
  if (consecutive_ > 0) daemon_bits |= to_bits(DaemonFault::kOverrun);

  const cvt::Estimate& e = out.estimate;
  const std::uint32_t est_latched = config_.numeric == Numeric::kFixed
                                        ? fixed_ekf_.latched_faults()
                                        : float_ekf_.latched_faults();
  TelemetryRecord rec;
  rec.cycle = cycle_;
  rec.time_us = static_cast<std::uint64_t>(wake_ns / 1000);
  rec.wake_latency_ns = latency_ns;
  rec.pedal_torque_nm = e.cyclist_torque_nm;
  rec.cadence_rad_s = e.crank_speed_rad_s;
  rec.wheel_speed_mps = e.bike_speed_mps;
  rec.strategy_torque_nm = out.requested.mg2_torque_target_nm;
  rec.motor_torque_nm = written.mg2_torque_target_nm;
  rec.fault_bits = daemon_bits;  // the CVT limiter's bits have their own field
  rec.strategy_generation = ran_generation;
  rec.limiter_state = out.safe_mode ? 1 : 0;
  rec.assist_level = level;
  rec.cvt_mg1_speed_target_rad_s = written.mg1_speed_target_rad_s;
  rec.cvt_mg1_speed_requested_rad_s = out.requested.mg1_speed_target_rad_s;
  rec.cvt_mg2_torque_nm = written.mg2_torque_target_nm;
  rec.cvt_mg2_torque_requested_nm = out.requested.mg2_torque_target_nm;
  rec.est_cyclist_torque_nm = e.cyclist_torque_nm;
  rec.est_bike_speed_mps = e.bike_speed_mps;
  rec.est_gradient_rad = e.gradient_rad;
  rec.est_fault_bits = e.fault_bits;
  rec.cvt_limiter_faults = out.limiter_faults;
  rec.est_mode = static_cast<std::uint8_t>(e.mode);
  rec.est_valid = e.valid;
  rec.cvt_mg1_torque_cap_nm = written.mg1_torque_limit_nm;
  rec.cvt_mg1_torque_cap_state = cap_state;
  rec.cvt = true;
  telemetry_.push(rec);

  daemon_bits_.store(daemon_bits, std::memory_order_relaxed);
  limiter_bits_.store(out.limiter_faults, std::memory_order_relaxed);
  limiter_latched_.store(out.latched, std::memory_order_relaxed);
  limiter_state_.store(out.safe_mode ? 1 : 0, std::memory_order_relaxed);
  est_mode_.store(static_cast<std::uint8_t>(e.mode), std::memory_order_relaxed);
  est_valid_.store(e.valid, std::memory_order_relaxed);
  est_faults_.store(e.fault_bits, std::memory_order_relaxed);
  est_latched_.store(est_latched, std::memory_order_relaxed);
  est_torque_nm_.store(e.cyclist_torque_nm, std::memory_order_relaxed);
  est_crank_rad_s_.store(e.crank_speed_rad_s, std::memory_order_relaxed);
  est_bike_mps_.store(e.bike_speed_mps, std::memory_order_relaxed);
  est_gradient_rad_.store(e.gradient_rad, std::memory_order_relaxed);
  est_mg1_rad_s_.store(e.mg1_speed_rad_s, std::memory_order_relaxed);
  mg1_target_rad_s_.store(written.mg1_speed_target_rad_s, std::memory_order_relaxed);
  mg1_requested_rad_s_.store(out.requested.mg1_speed_target_rad_s, std::memory_order_relaxed);
  mg2_requested_nm_.store(out.requested.mg2_torque_target_nm, std::memory_order_relaxed);
  cvt_safe_mode_.store(out.safe_mode, std::memory_order_relaxed);
  freewheel_mg1_rad_s_.store(out.freewheel_mg1_rad_s, std::memory_order_relaxed);
  mg1_cap_word_.store(pack_mg1_cap(written.mg1_torque_limit_nm, cap_state),
                      std::memory_order_relaxed);
  ++cycle_;
  cycles_.store(cycle_, std::memory_order_release);
}

}  // namespace ebike::assistd
