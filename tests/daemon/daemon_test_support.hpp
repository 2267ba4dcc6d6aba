// Shared fakes for tests/daemon: a scripted backend, in-test strategies that misbehave on
// purpose, a plugin directory assembled per test, and telemetry collection.
//
// Conventions
// - Units SI as ebike::law; times in ns unless the name says otherwise.
// - The fakes' tick-path members (read/write/step/reset) never allocate: the allocation test
//   runs them on the loop thread.
#pragma once

#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "ebike/assistd/backend.hpp"
#include "ebike/assistd/control_loop.hpp"
#include "ebike/assistd/strategy.hpp"
#include "ebike/assistd/telemetry.hpp"

namespace ebike::assistd::test {

inline std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// A rider pedalling steadily at 30 N·m, 60 rpm, 15 km/h; records every torque written.
class FakeBackend final : public Backend {
 public:
  static constexpr std::size_t kMaxWrites = 1 << 16;

  void read(BackendFrame& frame) noexcept override {
    frame.time_us = static_cast<std::uint64_t>(reads_.load() * 1000);
    frame.pedal_torque_nm = 30.0;
    frame.crank_angle_rad =
        std::fmod(static_cast<double>(reads_.load()) * 0.006, 6.283185307179586);
    frame.cadence_rad_s = 6.28;
    frame.wheel_speed_mps = 4.2;
    frame.valid = valid_.load();
    reads_.fetch_add(1);
  }
  void write(double motor_torque_nm) noexcept override {
    const std::size_t i = writes_.load();
    if (i < kMaxWrites) {
      torque_nm_[i] = motor_torque_nm;
      time_ns_[i] = now_ns();
    }
    writes_.store(i + 1);
  }
  [[nodiscard]] BackendStatus status() const override { return {true, false, 0, "fake"}; }
  [[nodiscard]] const char* name() const noexcept override { return "fake"; }

  std::atomic<std::uint64_t> reads_{0};
  std::atomic<std::size_t> writes_{0};
  std::atomic<bool> valid_{true};
  std::array<double, kMaxWrites> torque_nm_{};
  std::array<std::int64_t, kMaxWrites> time_ns_{};
};

enum class Misbehaviour { kNone, kNaN, kInfinity, kFault, kOutOfRange, kBusyWait };

// What the scripted in-test strategies (ScriptedStrategy here, ScriptedCvtStrategy in
// cvt_test_support.hpp) share: a name, a numeric, the one parameter of their constant command,
// and the script: from step `after_steps` on they misbehave as `misbehaviour` says (Kind: the
// drivetrain's list of misbehaviours). Counts steps; `resets` is counted by the resets.
template <class Base, class Kind>
class ScriptedStrategyBase : public Base {
 public:
  Kind misbehaviour = Kind::kNone;
  std::uint64_t after_steps = 0;
  std::atomic<std::uint64_t> steps{0};
  std::atomic<std::uint64_t> resets{0};

  [[nodiscard]] std::string_view name() const noexcept override { return name_; }
  [[nodiscard]] Numeric numeric() const noexcept override { return numeric_; }
  [[nodiscard]] const ParamValues& params() const noexcept override { return params_; }

 protected:
  ScriptedStrategyBase(std::string name, Numeric numeric, const char* param_name, double value)
      : name_(std::move(name)), numeric_(numeric) {
    params_.emplace_back(param_name, value);
  }
  // Counts a step; returns its index (0 for the first).
  std::uint64_t count_step() noexcept { return steps.fetch_add(1); }
  // Whether the step of that index misbehaves.
  [[nodiscard]] bool misbehaves(std::uint64_t step) const noexcept {
    return misbehaviour != Kind::kNone && step >= after_steps;
  }

 private:
  std::string name_;
  Numeric numeric_;
  ParamValues params_;
};

// Asks for a constant torque; from step `after_steps` on it misbehaves as told (busy-wait:
// every step from then on, or only `busy_steps` of them).
class ScriptedStrategy final : public ScriptedStrategyBase<Strategy, Misbehaviour> {
 public:
  ScriptedStrategy(std::string name, double torque_nm, Numeric numeric = Numeric::kFloat)
      : ScriptedStrategyBase(std::move(name), numeric, "torque_nm", torque_nm),
        torque_nm_(torque_nm) {}

  std::int64_t busy_ns = 0;
  std::uint64_t busy_steps = std::numeric_limits<std::uint64_t>::max();
  std::atomic<double> seed_command_nm{-1.0};

  StrategyStatus step_float(const law::AssistInput<flt::Numerics>&,
                            law::AssistCommand<flt::Numerics>& out) noexcept override {
    double t = torque_nm_;
    const StrategyStatus s = apply(t);
    out.motor_torque_nm = t;
    return s;
  }
  StrategyStatus step_fixed(const law::AssistInput<fixed::Numerics>&,
                            law::AssistCommand<fixed::Numerics>& out) noexcept override {
    double t = torque_nm_;
    const StrategyStatus s = apply(t);
    out.motor_torque_nm = std::isfinite(t)
                              ? fixed::Numerics::Torque::from_raw(static_cast<std::int64_t>(
                                    std::llround(std::min(t, 255.0) * 8388608.0)))
                              : fixed::Numerics::Torque::max();
    return s;
  }
  StrategyStatus reset_float(const law::AssistSeed<flt::Numerics>& seed) noexcept override {
    seed_command_nm.store(seed.last_command.motor_torque_nm);
    resets.fetch_add(1);
    return StrategyStatus::kOk;
  }
  StrategyStatus reset_fixed(const law::AssistSeed<fixed::Numerics>& seed) noexcept override {
    seed_command_nm.store(seed.last_command.motor_torque_nm.to_double());
    resets.fetch_add(1);
    return StrategyStatus::kOk;
  }

 private:
  StrategyStatus apply(double& t) noexcept {
    const std::uint64_t n = count_step();
    if (!misbehaves(n)) return StrategyStatus::kOk;
    switch (misbehaviour) {
      case Misbehaviour::kNaN:
        t = std::numeric_limits<double>::quiet_NaN();
        break;
      case Misbehaviour::kInfinity:
        t = std::numeric_limits<double>::infinity();
        break;
      case Misbehaviour::kOutOfRange:
        t = 1e6;
        break;
      case Misbehaviour::kFault:
        t = 0.0;
        return StrategyStatus::kFault;
      case Misbehaviour::kBusyWait:
        if (n - after_steps < busy_steps) {
          const std::int64_t until = now_ns() + busy_ns;
          while (now_ns() < until) {
          }
        }
        break;
      case Misbehaviour::kNone:
        break;
    }
    return StrategyStatus::kOk;
  }

  double torque_nm_;
};

// A loop configuration for tests: fast period, no real-time requests (shared machines).
inline constexpr std::uint32_t kNoDeadlineLatch = 1'000'000;

inline LoopConfig test_loop_config(std::uint32_t period_us = 500,
                                   Numeric numeric = Numeric::kFloat) {
  LoopConfig c;
  c.period_us = period_us;
  c.numeric = numeric;
  c.sched_fifo = false;
  c.lock_memory = false;
  c.assist_level = 3;
  c.telemetry_capacity = 1 << 16;
  // Without SCHED_FIFO a loaded machine wakes the loop late several times in a row; a latched
  // deadline fault stops stepping the strategy and would fail tests about something else. The
  // deadline monitor's own tests set the production limit (3) explicitly.
  c.overrun_limit = kNoDeadlineLatch;
  return c;
}

// Drains the loop's ring (the test is its only consumer when no hub runs).
inline void drain(SpscRing<TelemetryRecord>& ring, std::vector<TelemetryRecord>& out) {
  TelemetryRecord r;
  while (ring.pop(r)) out.push_back(r);
}

// Waits until pred() or the timeout; returns pred().
template <class Pred>
bool wait_for(Pred pred, std::chrono::milliseconds timeout = std::chrono::milliseconds(3000)) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > until) return pred();
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  return true;
}

// A plugin directory for one test: the built-in plugins named, plus the test plugins.
// The plugin host refuses group/other-writable directories: created 0755.
inline std::filesystem::path make_plugin_dir(const std::string& tag,
                                             const std::vector<std::string>& builtins,
                                             const std::vector<std::string>& test_plugins) {
  namespace fs = std::filesystem;
  const fs::path dir =
      fs::temp_directory_path() / ("ebike_daemon_test_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::permissions(dir, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                           fs::perms::others_read | fs::perms::others_exec);
  for (const auto& b : builtins)
    fs::copy_file(fs::path(EBIKE_BUILTIN_PLUGIN_DIR) / ("libebike_strategy_" + b + ".so"),
                  dir / ("libebike_strategy_" + b + ".so"));
  for (const auto& t : test_plugins)
    fs::copy_file(fs::path(EBIKE_DAEMON_TEST_PLUGIN_DIR) / ("libebike_test_strategy_" + t + ".so"),
                  dir / ("libebike_test_strategy_" + t + ".so"));
  for (const auto& entry : fs::directory_iterator(dir))
    fs::permissions(entry.path(), fs::perms::owner_read | fs::perms::owner_write |
                                      fs::perms::owner_exec | fs::perms::group_read |
                                      fs::perms::group_exec | fs::perms::others_read |
                                      fs::perms::others_exec);
  return dir;
}

}  // namespace ebike::assistd::test
