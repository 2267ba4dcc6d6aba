#include "ebike/harness/run.hpp"

#include <cmath>
#include <limits>

#include "ebike/sim/simulator.hpp"

namespace ebike::harness {

ChainConfig configure_for(const sim::Scenario& scenario, ChainConfig base) {
  const sim::BikeParams& bike = scenario.bike;
  base.law_params.rated_torque_nm = bike.motor.max_torque_nm;
  base.law_params.ct_torque_nm = bike.motor.max_torque_nm;
  base.law_params.wheel_radius_m = bike.wheel_radius_m;
  base.law_params.drivetrain_ratio = bike.crank_to_wheel_torque_ratio;
  base.limiter_params.max_torque_nm = bike.motor.max_torque_nm;
  base.limiter_params.wheel_radius_m = bike.wheel_radius_m;
  return base;
}

RunResult run_closed_loop(const sim::Scenario& scenario, Chain& chain,
                          const eval::MetricsOptions& metrics) {
  RunResult result;
  sim::Simulator simulator(scenario);
  const auto ticks = static_cast<std::size_t>(std::llround(scenario.duration_s / scenario.dt_s));
  result.ticks.reserve(ticks);
  std::vector<eval::TraceSample> trace;
  trace.reserve(ticks);
  while (!simulator.done()) {
    const law::AssistInput<flt::Numerics> input = sim::to_assist_input(simulator.sense());
    const ChainOutput output = chain.step(input);
    simulator.step(output.motor_torque_nm);
    const sim::Truth truth = simulator.truth();
    const eval::TraceSample sample{truth.time_s,
                                   truth.pedal_torque_nm,
                                   truth.motor_torque_nm,
                                   truth.wheel_speed_rad_s,
                                   truth.wheel_accel_rad_s2,
                                   truth.speed_mps,
                                   truth.rider_energy_j,
                                   truth.battery_energy_j,
                                   truth.distance_m};
    trace.push_back(sample);
    result.ticks.push_back({input, output, sample, truth.wheel_speed_rad_s});
    result.fault_bits_seen |= law::to_bits(output.faults);
  }
  result.metrics = eval::compute_metrics(trace, metrics);
  return result;
}

namespace {
void track(SampleError& e, std::size_t tick, double float_nm, double fixed_nm) {
  const double err = std::abs(float_nm - fixed_nm);
  if (err > e.max_abs_nm || std::isnan(err)) {
    e.max_abs_nm = std::isnan(err) ? std::numeric_limits<double>::infinity() : err;
    e.worst_tick = tick;
    e.float_at_worst_nm = float_nm;
    e.fixed_at_worst_nm = fixed_nm;
  }
}
}  // namespace

EquivalenceReport compare_float_fixed(const sim::Scenario& scenario, std::string_view law,
                                      const ChainConfig& config, const Tolerance& tolerance) {
  EquivalenceReport report;
  report.law = law;
  report.tolerance = tolerance;
  const auto float_chain = make_chain(law, NumericKind::Float, quantised(config));
  const auto fixed_chain = make_chain(law, NumericKind::Fixed, config);
  if (!float_chain || !fixed_chain) return report;
  const RunResult reference = run_closed_loop(scenario, *float_chain);
  for (std::size_t i = 0; i < reference.ticks.size(); ++i) {
    const TickRecord& tick = reference.ticks[i];
    const ChainOutput fixed_out = fixed_chain->step(tick.input);
    track(report.law_error, i, tick.output.law_torque_nm, fixed_out.law_torque_nm);
    track(report.motor_error, i, tick.output.motor_torque_nm, fixed_out.motor_torque_nm);
    if (fixed_out.state != tick.output.state) ++report.state_mismatches;
  }
  report.samples = reference.ticks.size();
  return report;
}

}  // namespace ebike::harness
