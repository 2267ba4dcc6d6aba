// Simulator throughput at the 1 kHz tick (scenarios built in code, no file I/O).
//
// Counters (rates over the benchmark's real, wall-clock time: UseRealTime, so time lost to
// other processes on a shared machine counts against the simulator — the conservative side):
//   sim_s_per_wall_s  simulated seconds per wall-clock second (the real-time factor)
//   x_target          sim_s_per_wall_s / 10,000: the target is >= 1 in Release
//   ticks_per_s       simulator ticks per wall second
// The ratio to the target is computed inside the run, so it needs no baseline from another
// machine; scripts/bench.sh also prints the with-chain variants against the bare simulator.
//
// Variants
//   BM_SimulatorHo30s            Ho's 30 s ride; a trivial proportional command (sim cost only)
//   BM_SimulatorFanEncoderGmm    Fan's bike, GMM sensor, encoder + Butterworth (costliest sensors)
//   BM_SimulatorHo30sChain/...   Ho's ride closed-loop with SPPT + limiter from the cores
//                                directly, float and fixed (what ebike-sim does per tick)
#include <benchmark/benchmark.h>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/host/limiter_convert.hpp"
#include "ebike/fixed/laws/ho.hpp"
#include "ebike/fixed/safety_limiter.hpp"
#include "ebike/float/laws/ho.hpp"
#include "ebike/float/safety_limiter.hpp"
#include "ebike/harness/run.hpp"
#include "ebike/sim/simulator.hpp"

namespace {

constexpr double kTargetRealTimeFactor = 10'000.0;

void set_counters(benchmark::State& state, double simulated_s, double dt_s) {
  state.counters["sim_s_per_wall_s"] = benchmark::Counter(simulated_s, benchmark::Counter::kIsRate);
  state.counters["x_target"] =
      benchmark::Counter(simulated_s / kTargetRealTimeFactor, benchmark::Counter::kIsRate);
  state.counters["ticks_per_s"] =
      benchmark::Counter(simulated_s / dt_s, benchmark::Counter::kIsRate);
}

// Construction is inside the timed loop on purpose: it copies the scenario (a few small
// vectors), which is part of what a batch of simulator runs costs; it is < 0.1 % of a 30 s run.
template <class Controller>
void run_scenario(benchmark::State& state, const ebike::sim::Scenario& scenario,
                  Controller controller) {
  double simulated_s = 0.0;
  for (auto _ : state) {
    ebike::sim::Simulator sim(scenario);
    auto control = controller();
    while (!sim.done()) sim.step(control(sim.sense()));
    benchmark::DoNotOptimize(sim.truth().distance_m);
    simulated_s += sim.truth().time_s;
  }
  set_counters(state, simulated_s, scenario.dt_s);
}

// A trivial proportional law so the frame is read and the motor path is exercised.
auto proportional() {
  return [] {
    return [](const ebike::sim::SensorFrame& frame) { return 0.5 * frame.pedal_torque_nm; };
  };
}

void BM_SimulatorHo30s(benchmark::State& state) {
  run_scenario(state, ebike::sim::ho_30s_30cpm_scenario(), proportional());
}
BENCHMARK(BM_SimulatorHo30s)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SimulatorFanEncoderGmm(benchmark::State& state) {
  ebike::sim::Scenario s = ebike::sim::ho_30s_30cpm_scenario();
  s.bike = ebike::sim::fan_giant_suede_e();
  s.rider.model = ebike::sim::RiderModel::FanPowerLimited;
  s.rider.cadence_mode = ebike::sim::CadenceMode::Geared;
  s.rider.initial_crank_angle_rad = 1.0;
  s.sensors.torque = ebike::sim::TorqueSensorKind::Gmm;
  s.sensors.wheel_speed = ebike::sim::WheelSpeedSensorKind::Encoder;
  run_scenario(state, s, proportional());
}
BENCHMARK(BM_SimulatorFanEncoderGmm)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SimulatorHo30sChainFloat(benchmark::State& state) {
  const ebike::sim::Scenario s = ebike::sim::ho_30s_30cpm_scenario();
  const auto cfg = ebike::harness::configure_for(s, ebike::harness::default_chain_config());
  run_scenario(state, s, [&cfg] {
    return [law = ebike::flt::Sppt{cfg.law_params},
            limiter = ebike::flt::SafetyLimiter{cfg.limiter_params}](
               const ebike::sim::SensorFrame& frame) mutable {
      const auto in = ebike::sim::to_assist_input(frame);
      return limiter.step(in, law.step(in)).motor_torque_nm;
    };
  });
}
BENCHMARK(BM_SimulatorHo30sChainFloat)
    ->Name("BM_SimulatorHo30sChain/float")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_SimulatorHo30sChainFixed(benchmark::State& state) {
  const ebike::sim::Scenario s = ebike::sim::ho_30s_30cpm_scenario();
  const auto cfg = ebike::harness::configure_for(s, ebike::harness::default_chain_config());
  const auto law_params = ebike::fixed::host::to_fixed(cfg.law_params);
  const auto limiter_params = ebike::fixed::host::to_fixed(cfg.limiter_params);
  run_scenario(state, s, [&law_params, &limiter_params] {
    // The conversions to and from Q formats stand for the sensor ADC and the motor driver.
    return [law = ebike::fixed::Sppt{law_params},
            limiter = ebike::fixed::SafetyLimiter{limiter_params}](
               const ebike::sim::SensorFrame& frame) mutable {
      const auto in = ebike::fixed::host::to_fixed(ebike::sim::to_assist_input(frame));
      return limiter.step(in, law.step(in)).motor_torque_nm.to_double();
    };
  });
}
BENCHMARK(BM_SimulatorHo30sChainFixed)
    ->Name("BM_SimulatorHo30sChain/fixed")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
