// Closed-loop runs of a scenario with a control chain, and the float-vs-fixed equivalence
// harness.
//
// Conventions
// - One chain step and one simulator step per tick (dt from the scenario).
// - The chain's parameters are matched to the scenario's bike before a run (rated torque,
//   wheel radius, drivetrain ratio): see configure_for().
// - Equivalence is open-loop on recorded inputs: the float chain rides the scenario
//   closed-loop; every tick's input is recorded; the fixed chain is fed the same inputs (as Q
//   formats) and every output sample is compared. Closing the loop on each numeric separately
//   would compare two different rides, not two implementations.
#pragma once

#include <cstddef>
#include <string_view>
#include <vector>

#include "ebike/eval/metrics.hpp"
#include "ebike/harness/chain.hpp"
#include "ebike/sim/scenario.hpp"

namespace ebike::harness {

// The chain parameters that must agree with the simulated bike.
[[nodiscard]] ChainConfig configure_for(const sim::Scenario& scenario, ChainConfig base);

struct TickRecord {
  law::AssistInput<flt::Numerics> input;
  ChainOutput output;
  eval::TraceSample truth;
  double wheel_speed_rad_s = 0.0;
};

struct RunResult {
  eval::RideMetrics metrics;
  std::vector<TickRecord> ticks;
  std::uint32_t fault_bits_seen = 0;  // OR of every tick's fault bits
};

[[nodiscard]] RunResult run_closed_loop(const sim::Scenario& scenario, Chain& chain,
                                        const eval::MetricsOptions& metrics = {});

struct Tolerance {
  double law_torque_nm = 0.0;
  double motor_torque_nm = 0.0;
};

struct SampleError {
  double max_abs_nm = 0.0;
  std::size_t worst_tick = 0;
  double float_at_worst_nm = 0.0;
  double fixed_at_worst_nm = 0.0;
};

struct EquivalenceReport {
  std::string_view law;
  std::size_t samples = 0;
  SampleError law_error;
  SampleError motor_error;
  std::size_t state_mismatches = 0;  // ticks where the limiter states differ
  Tolerance tolerance;
  [[nodiscard]] bool passed() const noexcept {
    return samples > 0 && law_error.max_abs_nm <= tolerance.law_torque_nm &&
           motor_error.max_abs_nm <= tolerance.motor_torque_nm && state_mismatches == 0;
  }
};

// Runs `law` in float closed-loop over the scenario (with quantised(config), so that both
// chains hold the same parameter values), replays the inputs into the fixed chain and
// compares every sample.
[[nodiscard]] EquivalenceReport compare_float_fixed(const sim::Scenario& scenario,
                                                    std::string_view law, const ChainConfig& config,
                                                    const Tolerance& tolerance);

}  // namespace ebike::harness
