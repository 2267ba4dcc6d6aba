// The plugin checker's engine (ebike-plugin-check and the tests): runs a loaded plugin's float
// and fixed implementations through the equivalence harness over a directory of scenarios.
//
// Conventions
// - Per scenario: the float instance + float safety limiter ride it closed-loop
//   (harness::run_closed_loop through PluginChain); every tick's input is replayed into the
//   fixed instance + fixed limiter; every sample of the law output and of the limited motor
//   output is compared against TorqueTolerance (law_nm, motor_nm), and the limiter states
//   must agree. Both instances' law outputs must be in range (below), and no step may fault.
// - Default tolerance: kGenericToleranceNm on the law and the motor output, except for a
//   plugin that IS a law of the cores: then that law's derived float/fixed bound from
//   ebike/harness/law_tolerance.hpp (the equivalence suite's table; motor output: plus the
//   limiter's share). "Is" is checked, not assumed from the name: on every ride the plugin's
//   float and fixed law outputs must equal, bit for bit, those of the core law of that name
//   (harness::make_chain, parameters rebuilt from the plugin's values through the built-in
//   catalog ebike/plugin/builtin/law_params.hpp) fed the same inputs. The bounds hold only in
//   the equivalence suite's set-up, so --param (options.params), --assist-level, --no-snap or
//   a ride longer than harness::kLawToleranceMaxRideS fall back to the generic value.
//   TorqueTolerance::reason says which applies and why. CheckOptions::tolerance_nm, when set,
//   replaces both.
// - Range: both law outputs must be finite and within [0, rated]; the float output with a
//   slack of kGenericToleranceNm (it has no quantisation error), the fixed output with the law
//   tolerance that applies.
// - Parameters: the plugin's defaults, then the scenario's bike for the parameters named like
//   harness::configure_for's (rated_torque_nm, ct_torque_nm, wheel_radius_m,
//   drivetrain_ratio), then the user's. With snap_params every value is rounded to a multiple
//   of 2^-15 inside its range: exact in every Q format of the cores with at least 15
//   fractional bits (Q16_15, Q8_23, Q0_31), so the two numerics hold the same values and
//   differ only by their arithmetic (the role of harness::quantised for the built-in chains).
// - Units: N·m; tolerances are absolute.
// - CVT drivetrain (ABI 1.1): instead of the scenario files, the presets of
//   ebike::cvt::scenarios (each cut to cvt_duration_s). The float instance rides each one
//   closed-loop: cvt::Simulator → float EKF (ebike/cvt/ekf.hpp) → plugin → simulator. Each
//   tick's Estimate is quantised once with the host converter (fixed::host::to_fixed); the
//   fixed instance gets the Q words and the float instance their exact doubles, so the two
//   differ only by their arithmetic, as in the core laws' equivalence test. MG1 target and MG2
//   target are compared per sample (cvt_tolerance(), or the user's values); both instances'
//   outputs must be finite and within the simulated plant's limits (|MG1| <= its maximum
//   speed, |MG2| <= its maximum torque, plus the tolerance); no step or reset may fault.
//   The rider's brake (the preset's brake force) reaches the plugin as the brake flag.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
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

// The default per-sample tolerance of a torque plugin that is not one of the built-in laws.
inline constexpr double kGenericToleranceNm = 1e-4;

// Per-sample float-vs-fixed tolerances of a torque plugin, N·m.
struct TorqueTolerance {
  double law_nm = kGenericToleranceNm;    // the plugin's own output
  double motor_nm = kGenericToleranceNm;  // after the limiters
  bool derived = false;  // from the built-in laws' table (not the user's or the generic value)
  std::string reason;    // why this tolerance applies (check_plugin; printed by the program)
};

// The candidate default for the plugin `name`: the derived bound of the law of the cores of
// that name, else kGenericToleranceNm. check_plugin grants the derived bound only after the
// identity check (see Conventions); the name alone proves nothing.
[[nodiscard]] TorqueTolerance default_tolerance(std::string_view name) noexcept;

// Per-sample float-vs-fixed tolerances of a CVT plugin (MG1 target, MG2 target).
struct CvtTolerance {
  double mg1_rad_s = 0.0;
  double mg2_nm = 0.0;
};

// The default CVT tolerances: the worst case, over every branch and every input the law's
// plausibility bounds admit, of the per-tick error bound that docs/cvt-control.md
// ("Equivalence tolerance") propagates from the Q formats of the built-in cvt_cadence law
// (ebike/fixed/cvt/control.hpp), with its parameters anywhere in the plugin's ranges (but
// diff_support_s = 0 and torque_rate_tau_s = 50 ms, the defaults), at any assist level, for a
// ride of `ticks` ticks: the rate limiter's step rounding and the step-through fallback add up
// over a ride (derivation: docs/plugins.md, "Checking a CVT plugin").
[[nodiscard]] CvtTolerance cvt_tolerance(std::size_t ticks) noexcept;

struct CheckOptions {
  std::filesystem::path scenario_dir;
  // Torque plugins: the per-sample tolerance of the law and the motor output; unset =
  // default_tolerance(the plugin's name).
  std::optional<double> tolerance_nm;
  std::map<std::string, double, std::less<>> params;  // user values, by name
  bool snap_params = true;
  // 1..5: this assist level for the whole of every ride. 0 (auto): a scenario's own
  // assist-level schedule, and kAutoAssistLevel for a scenario without one (it would ride with
  // assist off, level 0, and check nothing).
  std::uint8_t assist_level = 0;
  // CVT plugins: each preset ride is cut to this many seconds (the presets run 5..15 s).
  double cvt_duration_s = 4.0;
  // CVT plugins: per-sample tolerances; unset = cvt_tolerance(ticks of the ride).
  std::optional<double> cvt_tolerance_mg1_rad_s;
  std::optional<double> cvt_tolerance_mg2_nm;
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
  // CVT drivetrain: the rides compare MG1 / MG2 targets (the torque fields above stay 0;
  // out_of_range counts non-finite or beyond-the-plant targets of either numeric).
  bool cvt = false;
  double max_mg1_error_rad_s = 0.0;
  double max_mg2_error_nm = 0.0;
  std::size_t worst_mg1_tick = 0;
  std::size_t worst_mg2_tick = 0;
  CvtTolerance cvt_tolerance{};  // what this ride was checked against
  [[nodiscard]] bool passed(const TorqueTolerance& tolerance) const noexcept {
    if (!error.empty() || samples == 0 || out_of_range != 0 || faults != 0) return false;
    if (cvt) {
      return max_mg1_error_rad_s <= cvt_tolerance.mg1_rad_s &&
             max_mg2_error_nm <= cvt_tolerance.mg2_nm;
    }
    return max_law_error_nm <= tolerance.law_nm && max_motor_error_nm <= tolerance.motor_nm &&
           state_mismatches == 0;
  }
};

struct CheckReport {
  std::vector<ScenarioResult> scenarios;
  std::vector<std::string> errors;  // problems not tied to one scenario
  TorqueTolerance tolerance{};      // what the torque rides were checked against
  pluginhost::Drivetrain drivetrain = pluginhost::Drivetrain::kTorque;
  [[nodiscard]] bool passed() const noexcept;
};

// The *.toml files of a directory, sorted.
[[nodiscard]] std::vector<std::filesystem::path> scenario_files(const std::filesystem::path& dir);

// The parameter values the checker gives the plugin for one scenario (see Conventions).
[[nodiscard]] std::map<std::string, double, std::less<>> plugin_params(
    const pluginhost::PluginInfo& info, const sim::Scenario& scenario, const CheckOptions& options);

// Checks the loaded plugin `name`: a torque plugin over every scenario of
// options.scenario_dir, a CVT plugin over the ebike::cvt::scenarios presets.
[[nodiscard]] CheckReport check_plugin(pluginhost::PluginHost& host, std::string_view name,
                                       const CheckOptions& options);

}  // namespace ebike::plugincheck
