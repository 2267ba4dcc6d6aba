// ns per control tick of the whole chain — assist law then safety limiter — for every law, in
// float and in fixed point, on inputs recorded from the simulator.
//
// Why a recorded trace: a law's cost depends on its branch mix (pedalling, stopped crank,
// backward pedalling, brake, walk, level changes, speed fade), so a synthetic ramp would
// mis-weigh it. Each law rides the "mixed" scenario below closed-loop once, in its float chain,
// before any timing (the recording is in the static initialiser of the trace, outside every
// timed loop); its fixed twin is fed the same inputs converted to Q formats beforehand, so the
// timed loop of either numeric contains only law.step + limiter.step and an index wrap.
//
// Benchmarks, registered for every fixed::host::for_each_law_pair:
//   chain/<law>/float, chain/<law>/fixed       the cores directly (what the daemon runs)
//   harness/<law>/float, harness/<law>/fixed   ebike::harness::Chain: virtual call, SI doubles
//                                              in and out (the fixed one converts both ways)
//   limiter/float, limiter/fixed               the limiter alone on one law's recorded commands
// Counter ticks_per_s = control ticks per wall second; at a 1 kHz tick the real-time factor of
// the chain alone is ticks_per_s / 1000. scripts/bench.sh divides fixed by float per law.
#include <benchmark/benchmark.h>

#include <cstddef>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/host/limiter_convert.hpp"
#include "ebike/fixed/safety_limiter.hpp"
#include "ebike/float/laws/defaults.hpp"
#include "ebike/float/safety_limiter.hpp"
#include "ebike/harness/chain.hpp"
#include "ebike/harness/run.hpp"
#include "ebike/sim/scenario.hpp"

namespace {

using FInput = ebike::law::AssistInput<ebike::flt::Numerics>;
using XInput = ebike::law::AssistInput<ebike::fixed::Numerics>;
using FCommand = ebike::law::AssistCommand<ebike::flt::Numerics>;
using XCommand = ebike::law::AssistCommand<ebike::fixed::Numerics>;

// Ho's 30 s ride with every event a law reacts to, so that every branch is on the trace:
// level changes (0 = off, 1..5), a pause with the crank still, backward pedalling, a brake,
// walk assist. 30,000 ticks at 1 kHz.
ebike::sim::Scenario mixed_scenario() {
  ebike::sim::Scenario s = ebike::sim::ho_30s_30cpm_scenario();
  s.name = "bench_mixed";
  s.events.assist_level = {{0.0, 2}, {6.0, 4}, {10.0, 1}, {17.0, 5}, {22.0, 0}, {23.0, 3}};
  s.events.rider_pause = {{12.0, 14.0}};
  s.events.backpedal = {{14.0, 15.0}};
  s.events.brake = {{19.0, 20.0}};
  s.events.walk = {{26.0, 28.0}};
  return s;
}

struct LawTrace {
  std::vector<FInput> float_inputs;
  std::vector<XInput> fixed_inputs;
  std::vector<FCommand> float_commands;  // the law's request each tick, for limiter/*
  std::vector<XCommand> fixed_commands;
};

struct Setup {
  ebike::harness::ChainConfig config;
  std::map<std::string, LawTrace, std::less<>> traces;
};

const Setup& setup() {
  static const Setup s = [] {
    Setup out;
    const ebike::sim::Scenario scenario = mixed_scenario();
    out.config = ebike::harness::configure_for(scenario, ebike::harness::default_chain_config());
    for (const std::string_view law : ebike::harness::law_names()) {
      const auto chain =
          ebike::harness::make_chain(law, ebike::harness::NumericKind::Float, out.config);
      const ebike::harness::RunResult run = ebike::harness::run_closed_loop(scenario, *chain);
      LawTrace t;
      t.float_inputs.reserve(run.ticks.size());
      for (const ebike::harness::TickRecord& tick : run.ticks) {
        t.float_inputs.push_back(tick.input);
        t.fixed_inputs.push_back(ebike::fixed::host::to_fixed(tick.input));
        t.float_commands.push_back({tick.output.law_torque_nm});
        t.fixed_commands.push_back(
            ebike::fixed::host::to_fixed(FCommand{tick.output.law_torque_nm}));
      }
      out.traces.emplace(std::string(law), std::move(t));
    }
    return out;
  }();
  return s;
}

const LawTrace& trace(std::string_view law) { return setup().traces.find(law)->second; }

// One tick: law then limiter, as the daemon's control path. The index wraps by comparison
// (the trace is 30,000 ticks, not a power of two); the wrap happens once per 30,000 ticks.
template <class Law, class Limiter, class Inputs, class LawParams, class LimiterParams>
void run_chain(benchmark::State& state, const LawParams& law_params,
               const LimiterParams& limiter_params, const Inputs& inputs) {
  Law law{law_params};
  Limiter limiter{limiter_params};
  const std::size_t n = inputs.size();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto requested = law.step(inputs[i]);
    auto limited = limiter.step(inputs[i], requested);
    benchmark::DoNotOptimize(limited);
    if (++i == n) i = 0;
  }
  state.counters["ticks_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void run_harness(benchmark::State& state, std::string_view law,
                 ebike::harness::NumericKind numeric) {
  const auto chain = ebike::harness::make_chain(law, numeric, setup().config);
  const std::vector<FInput>& inputs = trace(law).float_inputs;
  const std::size_t n = inputs.size();
  std::size_t i = 0;
  for (auto _ : state) {
    auto out = chain->step(inputs[i]);
    benchmark::DoNotOptimize(out);
    if (++i == n) i = 0;
  }
  state.counters["ticks_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

template <class Limiter, class Params, class Inputs, class Commands>
void run_limiter(benchmark::State& state, const Params& params, const Inputs& inputs,
                 const Commands& commands) {
  Limiter limiter{params};
  const std::size_t n = inputs.size();
  std::size_t i = 0;
  for (auto _ : state) {
    auto limited = limiter.step(inputs[i], commands[i]);
    benchmark::DoNotOptimize(limited);
    if (++i == n) i = 0;
  }
  state.counters["ticks_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// The limiter-alone trace: SPPT's commands (Ho's reference law, a torque that pulses with
// the crank, so the slew and envelope rules are exercised every turn).
constexpr std::string_view kLimiterTraceLaw = "sppt";

const int kRegistered = [] {
  ebike::fixed::host::for_each_law_pair([](auto pair) {
    using P = decltype(pair);
    const std::string name(P::name);
    benchmark::RegisterBenchmark(("chain/" + name + "/float").c_str(), [](benchmark::State& state) {
      const auto& cfg = setup().config;
      run_chain<typename P::float_law, ebike::flt::SafetyLimiter>(
          state, cfg.law_params, cfg.limiter_params, trace(P::name).float_inputs);
    });
    benchmark::RegisterBenchmark(("chain/" + name + "/fixed").c_str(), [](benchmark::State& state) {
      const auto& cfg = setup().config;
      run_chain<typename P::fixed_law, ebike::fixed::SafetyLimiter>(
          state, ebike::fixed::host::to_fixed(cfg.law_params),
          ebike::fixed::host::to_fixed(cfg.limiter_params), trace(P::name).fixed_inputs);
    });
  });
  for (const std::string_view law : ebike::harness::law_names()) {
    const std::string name(law);
    benchmark::RegisterBenchmark(("harness/" + name + "/float").c_str(),
                                 [law](benchmark::State& state) {
                                   run_harness(state, law, ebike::harness::NumericKind::Float);
                                 });
    benchmark::RegisterBenchmark(("harness/" + name + "/fixed").c_str(),
                                 [law](benchmark::State& state) {
                                   run_harness(state, law, ebike::harness::NumericKind::Fixed);
                                 });
  }
  benchmark::RegisterBenchmark("limiter/float", [](benchmark::State& state) {
    const LawTrace& t = trace(kLimiterTraceLaw);
    run_limiter<ebike::flt::SafetyLimiter>(state, setup().config.limiter_params, t.float_inputs,
                                           t.float_commands);
  });
  benchmark::RegisterBenchmark("limiter/fixed", [](benchmark::State& state) {
    const LawTrace& t = trace(kLimiterTraceLaw);
    run_limiter<ebike::fixed::SafetyLimiter>(
        state, ebike::fixed::host::to_fixed(setup().config.limiter_params), t.fixed_inputs,
        t.fixed_commands);
  });
  return 0;
}();

}  // namespace
