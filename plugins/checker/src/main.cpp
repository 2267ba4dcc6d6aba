// ebike-plugin-check: loads one strategy plugin through the plugin host (with all of its
// checks), prints its descriptor, and checks that its float and fixed implementations agree
// over the scenario suite (ebike/plugincheck/check.hpp). Exit code 0 = PASS, 1 = FAIL.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <variant>
#include <vector>

#include "ebike/plugincheck/check.hpp"
#include "ebike/pluginhost/plugin_host.hpp"

namespace {

namespace fs = std::filesystem;
using ebike::pluginhost::PluginInfo;

void print_descriptor(const PluginInfo& info) {
  fmt::print("plugin      {} {}\n", info.name, info.version);
  fmt::print("file        {}\n", info.path.string());
  fmt::print("ABI         {}.{}\n", info.abi_major, info.abi_minor);
  fmt::print("numerics    {}{}{}\n", info.provides_float ? "float" : "",
             info.provides_float && info.provides_fixed ? " + " : "",
             info.provides_fixed ? "fixed" : "");
  fmt::print("drivetrain  {}\n",
             info.drivetrain == ebike::pluginhost::Drivetrain::kCvt ? "cvt" : "torque");
  fmt::print("description {}\n", info.description);
  fmt::print("parameters  {}\n", info.params.size());
  for (const auto& p : info.params) {
    fmt::print("  {:<32} {:>10g}  [{:g}, {:g}]  {}\n", p.name, p.default_value, p.min_value,
               p.max_value, p.description);
  }
}

void print_cvt_report(const ebike::plugincheck::CheckReport& report) {
  fmt::print("\n{:<26} {:>8} {:>14} {:>14} {:>6} {:>6}  {}\n", "ride", "samples", "max|dMG1|rad/s",
             "max|dMG2|Nm", "range", "faults", "verdict");
  for (const auto& s : report.scenarios) {
    if (!s.error.empty()) {
      fmt::print("{:<26} {}  FAIL\n", s.scenario, s.error);
      continue;
    }
    fmt::print("{:<26} {:>8} {:>14.3e} {:>14.3e} {:>6} {:>6}  {}\n", s.scenario, s.samples,
               s.max_mg1_error_rad_s, s.max_mg2_error_nm, s.out_of_range, s.faults,
               s.passed(report.tolerance) ? "PASS" : "FAIL");
  }
  for (const auto& e : report.errors) fmt::print("error: {}\n", e);
}

void print_report(const ebike::plugincheck::CheckReport& report) {
  if (report.drivetrain == ebike::pluginhost::Drivetrain::kCvt) {
    print_cvt_report(report);
    return;
  }
  const ebike::plugincheck::TorqueTolerance& t = report.tolerance;
  fmt::print("\ntolerance   {:g} N·m law, {:g} N·m motor: {}\n", t.law_nm, t.motor_nm, t.reason);
  fmt::print("\n{:<30} {:>8} {:>12} {:>12} {:>7} {:>6} {:>6}  {}\n", "scenario", "samples",
             "max|dlaw|Nm", "max|dmot|Nm", "states", "range", "faults", "verdict");
  for (const auto& s : report.scenarios) {
    if (!s.error.empty()) {
      fmt::print("{:<30} {}  FAIL\n", s.scenario, s.error);
      continue;
    }
    fmt::print("{:<30} {:>8} {:>12.3e} {:>12.3e} {:>7} {:>6} {:>6}  {}\n", s.scenario, s.samples,
               s.max_law_error_nm, s.max_motor_error_nm, s.state_mismatches, s.out_of_range,
               s.faults, s.passed(report.tolerance) ? "PASS" : "FAIL");
  }
  for (const auto& e : report.errors) fmt::print("error: {}\n", e);
}

// CLI11's NonNegativeNumber lets NaN through (no comparison with NaN is false): a tolerance
// must be a finite number >= 0, or the check would pass everything.
const CLI::Validator kFiniteNonNegative(
    [](std::string& text) -> std::string {
      double v = 0.0;
      if (!CLI::detail::lexical_cast(text, v) || !std::isfinite(v) || v < 0.0)
        return "must be a finite number >= 0, got '" + text + "'";
      return {};
    },
    "FINITE >= 0");

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Checks a strategy plugin: loads it with the daemon's checks, prints its descriptor, and "
      "compares its float and fixed implementations sample by sample over the scenario suite "
      "(float instance + float limiter ride closed-loop; the recorded inputs are replayed into "
      "the fixed instance + fixed limiter). A CVT-drivetrain plugin rides the CVT presets with "
      "the float EKF in the loop and its MG1 / MG2 targets are compared. Exit code 0 = PASS, "
      "1 = FAIL.",
      "ebike-plugin-check"};
  fs::path plugin;
  fs::path plugin_dir;
  fs::path scenario_dir = EBIKE_DEFAULT_SCENARIO_DIR;
  double tolerance_nm = 0.0;  // used only when given (app.count)
  std::vector<std::string> param_args;
  bool no_snap = false;
  unsigned assist_level = 0;
  app.add_option("plugin", plugin, "plugin file (.so), a path or a name inside --plugin-dir")
      ->required();
  app.add_option("--plugin-dir", plugin_dir,
                 "directory the plugin must resolve inside (default: the plugin file's directory)");
  app.add_option("--scenarios", scenario_dir,
                 "directory of *.toml scenario files (torque plugins; a CVT plugin rides the "
                 "ebike::cvt::scenarios presets)")
      ->capture_default_str();
  app.add_option("--tolerance-nm", tolerance_nm,
                 "torque plugins: largest |float - fixed| accepted per sample, N·m, of the law "
                 "and of the motor output (default: 1e-4; for a plugin whose outputs equal a "
                 "built-in law's bit for bit, ridden with the default parameters, schedules "
                 "and rides <= 70 s, that law's derived bound, ebike/harness/law_tolerance.hpp, "
                 "with the limiter's 1e-4 on the motor)")
      ->check(kFiniteNonNegative);
  app.add_option("--param", param_args, "a parameter value NAME=VALUE (repeatable)");
  app.add_flag("--no-snap", no_snap,
               "give parameters as they are instead of rounded to multiples of 2^-15 (exact in "
               "every Q format)");
  app.add_option("--assist-level", assist_level,
                 "ride every scenario at this assist level (1..5); 0 = each scenario's own "
                 "schedule, level 3 "
                 "for a scenario without one")
      ->capture_default_str()
      ->check(CLI::Range(0u, 5u));
  double cvt_duration_s = 4.0;
  double tolerance_mg1 = 0.0;
  double tolerance_mg2 = 0.0;
  app.add_option("--cvt-duration-s", cvt_duration_s,
                 "CVT plugins: length of each preset ride (cut), s")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--tolerance-mg1-rad-s", tolerance_mg1,
                 "CVT plugins: largest |float - fixed| MG1 target per sample, rad/s (default: "
                 "the Q-format bound of the built-in CVT law for the ride's length)")
      ->check(kFiniteNonNegative);
  app.add_option("--tolerance-mg2-nm", tolerance_mg2,
                 "CVT plugins: largest |float - fixed| MG2 target per sample, N·m (default: the "
                 "Q-format bound of the built-in CVT law)")
      ->check(kFiniteNonNegative);
  CLI11_PARSE(app, argc, argv);

  ebike::plugincheck::CheckOptions options;
  options.scenario_dir = scenario_dir;
  if (app.count("--tolerance-nm") != 0) options.tolerance_nm = tolerance_nm;
  options.snap_params = !no_snap;
  options.assist_level = static_cast<std::uint8_t>(assist_level);
  options.cvt_duration_s = cvt_duration_s;
  if (app.count("--tolerance-mg1-rad-s") != 0) options.cvt_tolerance_mg1_rad_s = tolerance_mg1;
  if (app.count("--tolerance-mg2-nm") != 0) options.cvt_tolerance_mg2_nm = tolerance_mg2;
  for (const std::string& arg : param_args) {
    const auto eq = arg.find('=');
    try {
      if (eq == std::string::npos || eq == 0) throw std::invalid_argument(arg);
      std::size_t used = 0;
      const std::string value = arg.substr(eq + 1);
      const double v = std::stod(value, &used);
      if (used != value.size()) throw std::invalid_argument(arg);
      options.params[arg.substr(0, eq)] = v;
    } catch (const std::exception&) {
      fmt::print(stderr, "--param {}: expected NAME=VALUE with a number\n", arg);
      return 1;
    }
  }

  if (plugin_dir.empty())
    plugin_dir = plugin.has_parent_path() ? plugin.parent_path() : fs::path(".");
  ebike::pluginhost::PluginHost host(plugin_dir);
  // The command line's path is relative to the working directory (the host's relative paths
  // are relative to the plugin directory).
  auto loaded = host.load(fs::absolute(plugin));
  if (const auto* e = std::get_if<ebike::pluginhost::HostError>(&loaded)) {
    fmt::print("refused: {}\nFAIL\n", e->message);
    return 1;
  }
  const std::string& name = std::get<std::string>(loaded);
  print_descriptor(*host.find(name));
  const auto report = ebike::plugincheck::check_plugin(host, name, options);
  print_report(report);
  const bool passed = report.passed();
  if (report.drivetrain == ebike::pluginhost::Drivetrain::kCvt && !report.scenarios.empty()) {
    ebike::plugincheck::CvtTolerance t{};
    for (const auto& s : report.scenarios) {
      t.mg1_rad_s = std::max(t.mg1_rad_s, s.cvt_tolerance.mg1_rad_s);
      t.mg2_nm = std::max(t.mg2_nm, s.cvt_tolerance.mg2_nm);
    }
    fmt::print("\n{} (tolerance MG1 {:g} rad/s on the longest ride, MG2 {:g} N·m)\n",
               passed ? "PASS" : "FAIL", t.mg1_rad_s, t.mg2_nm);
  } else {
    const ebike::plugincheck::TorqueTolerance& t = report.tolerance;
    fmt::print("\n{} (tolerance {:g} N·m law, {:g} N·m motor{})\n", passed ? "PASS" : "FAIL",
               t.law_nm, t.motor_nm,
               t.derived ? "; derived for the built-in law '" + name + "'" : std::string{});
    if (!t.derived && !t.reason.empty()) fmt::print("({})\n", t.reason);
  }
  std::fflush(stdout);
  return passed ? 0 : 1;
}
