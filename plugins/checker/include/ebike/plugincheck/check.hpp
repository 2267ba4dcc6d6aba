// The plugin checker's engine (ebike-plugin-check and the tests): runs a loaded plugin's float
// and fixed implementations through the equivalence harness over a directory of scenarios.
//
// Conventions
// - Per scenario: the float instance + float safety limiter ride it closed-loop
//   (harness::run_closed_loop through PluginChain); every tick's input is replayed into the
//   fixed instance + fixed limiter; every sample of the law output and of the limited motor
//   output is compared against tolerance_nm, and the limiter states must agree. Both
//   instances' law outputs must be finite and within [0, rated] (the scenario's motor rating,
//   plus the tolerance), and no step may fault.
// - Parameters: the plugin's defaults, then the scenario's bike for the parameters named like
//   harness::configure_for's (rated_torque_nm, ct_torque_nm, wheel_radius_m,
//   drivetrain_ratio), then the user's. With snap_params every value is rounded to a multiple
//   of 2^-15 inside its range: exact in every Q format of the cores with at least 15
//   fractional bits (Q16_15, Q8_23, Q0_31), so the two numerics hold the same values and
//   differ only by their arithmetic (the role of harness::quantised for the built-in chains).
// - Units: N·m; tolerances are absolute.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "ebike/harness/chain.hpp"
#include "ebike/law/safety.hpp"
#include "ebike/pluginhost/plugin_host.hpp"
#include "ebike/sim/scenario.hpp"

namespace ebike::plugincheck {

// A harness chain around one plugin instance (either numeric) and the safety limiter of the
// same numeric. Input and outputs in float numerics, as every harness::Chain.
class PluginChain final : public harness::Chain {
 public:
  PluginChain(std::unique_ptr<pluginhost::StrategyInstance> instance,
              const law::LimiterParams<flt::Numerics>& limiter);
  ~PluginChain() override;

  harness::ChainOutput step(const law::AssistInput<flt::Numerics>& in) override;
  void rider_reset() override;
  [[nodiscard]] std::string_view law_name() const override;
  [[nodiscard]] harness::NumericKind numeric() const override;
  // Steps that returned StepStatus::kFault so far.
  [[nodiscard]] std::size_t faults() const noexcept { return faults_; }

 private:
  struct Limiters;
  std::unique_ptr<pluginhost::StrategyInstance> instance_;
  std::unique_ptr<Limiters> limiters_;
  std::size_t faults_ = 0;
};

inline constexpr std::uint8_t kAutoAssistLevel = 3;

struct CheckOptions {
  std::filesystem::path scenario_dir;
  double tolerance_nm = 1e-4;
  std::map<std::string, double, std::less<>> params;  // user values, by name
  bool snap_params = true;
  // 1..5: this assist level for the whole of every ride. 0 (auto): a scenario's own
  // assist-level schedule, and kAutoAssistLevel for a scenario without one (it would ride with
  // assist off, level 0, and check nothing).
  std::uint8_t assist_level = 0;
};

struct ScenarioResult {
  std::string scenario;  // file stem
  std::size_t samples = 0;
  double max_law_error_nm = 0.0;    // |float − fixed| of the plugin's own output
  double max_motor_error_nm = 0.0;  // after the limiters
  std::size_t worst_tick = 0;       // of the motor error
  std::size_t state_mismatches = 0;
  std::size_t out_of_range = 0;  // non-finite or outside [0, rated] law outputs (either numeric)
  std::size_t faults = 0;        // steps that faulted (either numeric)
  double rated_torque_nm = 0.0;
  std::string error;  // set when the scenario could not run (load, create)
  [[nodiscard]] bool passed(double tolerance_nm) const noexcept {
    return error.empty() && samples > 0 && max_law_error_nm <= tolerance_nm &&
           max_motor_error_nm <= tolerance_nm && state_mismatches == 0 && out_of_range == 0 &&
           faults == 0;
  }
};

struct CheckReport {
  std::vector<ScenarioResult> scenarios;
  std::vector<std::string> errors;  // problems not tied to one scenario
  double tolerance_nm = 0.0;
  [[nodiscard]] bool passed() const noexcept;
};

// The *.toml files of a directory, sorted.
[[nodiscard]] std::vector<std::filesystem::path> scenario_files(const std::filesystem::path& dir);

// The parameter values the checker gives the plugin for one scenario (see Conventions).
[[nodiscard]] std::map<std::string, double, std::less<>> plugin_params(
    const pluginhost::PluginInfo& info, const sim::Scenario& scenario, const CheckOptions& options);

// Checks the loaded plugin `name` over every scenario of options.scenario_dir.
[[nodiscard]] CheckReport check_plugin(pluginhost::PluginHost& host, std::string_view name,
                                       const CheckOptions& options);

}  // namespace ebike::plugincheck
