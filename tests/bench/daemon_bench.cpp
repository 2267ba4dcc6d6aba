// Cost of a strategy hot swap on the daemon's loop thread (issue 3 goal: <= 10 us).
//
// What is timed: the loop's own swap path, ControlLoop::take_pending() — take the pending
// instance from the mailbox, reset() it with the bumpless seed, put the old one in the retired
// slot, publish — as the loop measures it itself (SwapEvent::cost_ns, two CLOCK_MONOTONIC
// reads around that code). The benchmark does not re-implement the swap: it only offers a new
// instance, waits for the running loop to take it at its next cycle boundary, reads the cost
// record (take_swap_events) and hands it to Google Benchmark as manual time. The loop has no
// way to run a tick synchronously, so every iteration costs one period of wall time.
//
// Variants: the built-in plugins (through the C ABI, as the daemon runs them) in both
// numerics, and a strategy with an empty reset() that isolates the loop's bookkeeping from the
// plugin's reset. BM_ClockPair, the baseline measured in the same run, is the floor of the
// measurement: the two clock reads every cost_ns includes.
//
// Conventions: times in ns; the loop runs at the daemon's defaults (1000 us period, SCHED_FIFO
// 50 and mlockall where permitted: counters rt_fifo/mem_locked say whether they were granted).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "ebike/assistd/backends.hpp"
#include "ebike/assistd/control_loop.hpp"
#include "ebike/assistd/plugin_strategy.hpp"
#include "ebike/pluginhost/plugin_host.hpp"

namespace {

using ebike::assistd::ControlLoop;
using ebike::assistd::LoopConfig;
using ebike::assistd::Numeric;
using ebike::assistd::Strategy;
using ebike::assistd::StrategyStatus;
using ebike::assistd::SwapReason;

constexpr std::uint32_t kPeriodUs = 1000;  // the daemon's default period
constexpr double kGoalNs = 10'000.0;       // issue 3: a swap costs at most 10 us of the loop

// EBIKE_PLUGIN_DIR overrides the build tree's plugin directory (installed plugins, another build).
std::filesystem::path plugin_dir() {
  if (const char* dir = std::getenv("EBIKE_PLUGIN_DIR"); dir != nullptr && *dir != '\0') return dir;
  return EBIKE_BUILTIN_PLUGIN_DIR;
}

// One host for the whole program: loading the libraries is management work, not part of a swap.
ebike::pluginhost::PluginHost& host() {
  static ebike::pluginhost::PluginHost h(plugin_dir());
  static const bool loaded = [] {
    for (const auto& error : h.load_all())
      std::fprintf(stderr, "daemon_bench: %s\n", error.message.c_str());
    return true;
  }();
  static_cast<void>(loaded);
  return h;
}

// Reset does nothing: what is left of the swap cost is the loop's mailbox and bookkeeping.
class EmptyStrategy final : public Strategy {
 public:
  explicit EmptyStrategy(Numeric numeric) : numeric_(numeric) {}
  StrategyStatus step_float(
      const ebike::law::AssistInput<ebike::flt::Numerics>&,
      ebike::law::AssistCommand<ebike::flt::Numerics>& out) noexcept override {
    out.motor_torque_nm = 0.0;
    return StrategyStatus::kOk;
  }
  StrategyStatus step_fixed(
      const ebike::law::AssistInput<ebike::fixed::Numerics>&,
      ebike::law::AssistCommand<ebike::fixed::Numerics>& out) noexcept override {
    out.motor_torque_nm = ebike::fixed::Numerics::Torque::zero();
    return StrategyStatus::kOk;
  }
  StrategyStatus reset_float(
      const ebike::law::AssistSeed<ebike::flt::Numerics>&) noexcept override {
    return StrategyStatus::kOk;
  }
  StrategyStatus reset_fixed(
      const ebike::law::AssistSeed<ebike::fixed::Numerics>&) noexcept override {
    return StrategyStatus::kOk;
  }
  [[nodiscard]] std::string_view name() const noexcept override { return "empty"; }
  [[nodiscard]] Numeric numeric() const noexcept override { return numeric_; }
  [[nodiscard]] const ebike::assistd::ParamValues& params() const noexcept override {
    return params_;
  }

 private:
  Numeric numeric_;
  ebike::assistd::ParamValues params_;
};

// name "empty": EmptyStrategy; otherwise a plugin instance with its default parameters.
std::unique_ptr<Strategy> make_strategy(const std::string& name, Numeric numeric) {
  if (name == "empty") return std::make_unique<EmptyStrategy>(numeric);
  auto made = ebike::assistd::make_plugin_strategy(host(), name, numeric, {});
  if (auto* error = std::get_if<std::string>(&made)) throw std::runtime_error(name + ": " + *error);
  return std::get<std::unique_ptr<Strategy>>(std::move(made));
}

// Polls with short sleeps: the benchmark thread is the management side and must not take the
// loop's core away from it on a 2-core machine.
template <class Predicate>
bool wait_for(Predicate done, std::chrono::milliseconds timeout = std::chrono::milliseconds(2000)) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!done()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  return true;
}

double percentile(std::vector<std::int64_t> values, double fraction) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const auto rank =
      static_cast<std::size_t>(fraction * static_cast<double>(values.size() - 1) + 0.5);
  return static_cast<double>(values[rank]);
}

void BM_Swap(benchmark::State& state, const std::string& strategy, Numeric numeric) {
  try {
    ebike::assistd::BackendConfig backend_config;  // the daemon's default: the simulated bike
    backend_config.period_us = kPeriodUs;
    ebike::assistd::BackendMade backend = ebike::assistd::make_backend(backend_config);
    if (!backend.backend) throw std::runtime_error("sim backend: " + backend.error);

    LoopConfig config;  // the daemon's defaults: SCHED_FIFO 50, mlockall
    config.period_us = kPeriodUs;
    config.numeric = numeric;
    const std::string fallback = strategy == "empty" ? "empty" : "noassist";
    ControlLoop loop(config, *backend.backend, make_strategy(strategy, numeric),
                     make_strategy(fallback, numeric));
    loop.start();
    const auto warnings = loop.status().warnings;
    bool fifo = true;
    bool locked = true;
    for (const auto& w : warnings) {
      if (w.find("SCHED_FIFO") != std::string::npos) fifo = false;
      if (w.find("mlockall") != std::string::npos) locked = false;
    }
    // A few ordinary ticks first: the chain, the backend and the caches are warm, as in a
    // running daemon.
    if (!wait_for([&] { return loop.cycles() >= 20; }))
      throw std::runtime_error("the loop does not tick");

    std::vector<std::int64_t> costs;
    costs.reserve(static_cast<std::size_t>(state.max_iterations));
    for (auto _ : state) {
      // Management side, not timed: create the instance (what Daemon::switch_strategy does on
      // its caller's thread) and offer it.
      if (loop.offer(make_strategy(strategy, numeric)) != nullptr)
        throw std::runtime_error("mailbox busy");
      std::vector<ebike::assistd::SwapEvent> events;
      const bool taken = wait_for([&] {
        for (const auto& e : loop.take_swap_events()) events.push_back(e);
        return !events.empty();
      });
      if (!taken) throw std::runtime_error("the loop did not take the strategy");
      const auto& e = events.back();
      if (e.reason != SwapReason::kRequest)
        throw std::runtime_error("swap to the fallback: the strategy faulted");
      costs.push_back(e.cost_ns);
      state.SetIterationTime(static_cast<double>(e.cost_ns) * 1e-9);
      // Empty the retired slot, or the loop would (rightly) refuse the next swap.
      if (loop.collect_retired() != 1) throw std::runtime_error("the old strategy was not retired");
    }
    const ebike::assistd::LoopStatus status = loop.status();
    loop.stop();

    double sum = 0.0;
    for (const auto c : costs) sum += static_cast<double>(c);
    const double mean = costs.empty() ? 0.0 : sum / static_cast<double>(costs.size());
    state.counters["swap_ns"] = mean;
    state.counters["p50_ns"] = percentile(costs, 0.50);
    state.counters["p99_ns"] = percentile(costs, 0.99);
    state.counters["max_ns"] =
        costs.empty() ? 0.0 : static_cast<double>(*std::max_element(costs.begin(), costs.end()));
    state.counters["x_period"] = mean / (static_cast<double>(kPeriodUs) * 1000.0);
    state.counters["x_goal"] = mean / kGoalNs;
    state.counters["tick_max_work_ns"] = static_cast<double>(status.max_work_ns);
    state.counters["rt_fifo"] = fifo ? 1.0 : 0.0;
    state.counters["mem_locked"] = locked ? 1.0 : 0.0;
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
  }
}

// The measurement floor: the two CLOCK_MONOTONIC reads that bracket every recorded swap.
void BM_ClockPair(benchmark::State& state) {
  for (auto _ : state) {
    timespec a{};
    timespec b{};
    clock_gettime(CLOCK_MONOTONIC, &a);
    clock_gettime(CLOCK_MONOTONIC, &b);
    benchmark::DoNotOptimize(a);
    benchmark::DoNotOptimize(b);
  }
}
BENCHMARK(BM_ClockPair);

// One swap per loop period: 1000 iterations take about 1.2 s of wall time per variant.
constexpr benchmark::IterationCount kSwaps = 1000;

void register_swaps() {
  for (const char* strategy : {"empty", "proportional", "sppt", "hybrid"}) {
    for (const Numeric numeric : {Numeric::kFloat, Numeric::kFixed}) {
      const std::string name =
          std::string("swap/") + strategy + "/" + std::string(ebike::assistd::to_string(numeric));
      benchmark::RegisterBenchmark(name.c_str(), BM_Swap, std::string(strategy), numeric)
          ->UseManualTime()
          ->Iterations(kSwaps)
          ->Unit(benchmark::kNanosecond);
    }
  }
}

// Registered before main() runs (benchmark_main parses the command line afterwards).
[[maybe_unused]] const bool registered = (register_swaps(), true);

}  // namespace
