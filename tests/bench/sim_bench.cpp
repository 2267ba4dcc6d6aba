// Simulator throughput at the 1 kHz tick on Ho's 30 s scenario (built in code, no file I/O).
// Counter sim_s_per_wall_s = simulated seconds per wall-clock second; target ≥ 10,000 in Release.
#include "ebike/sim/simulator.hpp"

#include <benchmark/benchmark.h>

namespace {

void run_scenario(benchmark::State& state, const ebike::sim::Scenario& scenario) {
  double simulated_s = 0.0;
  for (auto _ : state) {
    ebike::sim::Simulator sim(scenario);
    double command = 0.0;
    while (!sim.done()) {
      // A trivial proportional law so the frame is read and the motor path is exercised.
      command = 0.5 * sim.sense().pedal_torque_nm;
      sim.step(command);
    }
    benchmark::DoNotOptimize(sim.truth().distance_m);
    simulated_s += sim.truth().time_s;
  }
  state.counters["sim_s_per_wall_s"] = benchmark::Counter(simulated_s, benchmark::Counter::kIsRate);
  state.counters["ticks_per_s"] =
      benchmark::Counter(simulated_s / scenario.dt_s, benchmark::Counter::kIsRate);
}

void BM_SimulatorHo30s(benchmark::State& state) { run_scenario(state, ebike::sim::ho_30s_30cpm_scenario()); }
BENCHMARK(BM_SimulatorHo30s)->Unit(benchmark::kMillisecond);

void BM_SimulatorFanEncoderGmm(benchmark::State& state) {
  ebike::sim::Scenario s = ebike::sim::ho_30s_30cpm_scenario();
  s.bike = ebike::sim::fan_giant_suede_e();
  s.rider.model = ebike::sim::RiderModel::FanPowerLimited;
  s.rider.cadence_mode = ebike::sim::CadenceMode::Geared;
  s.rider.initial_crank_angle_rad = 1.0;
  s.sensors.torque = ebike::sim::TorqueSensorKind::Gmm;
  s.sensors.wheel_speed = ebike::sim::WheelSpeedSensorKind::Encoder;
  run_scenario(state, s);
}
BENCHMARK(BM_SimulatorFanEncoderGmm)->Unit(benchmark::kMillisecond);

}  // namespace
