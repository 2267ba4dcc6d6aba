// ebike-plugin-check: loads one strategy plugin through the plugin host (with all of its
// checks), prints its descriptor, and checks that its float and fixed implementations agree
// over the scenario suite (ebike/plugincheck/check.hpp). Exit code 0 = PASS, 1 = FAIL.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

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
  fmt::print("description {}\n", info.description);
  fmt::print("parameters  {}\n", info.params.size());
  for (const auto& p : info.params) {
    fmt::print("  {:<32} {:>10g}  [{:g}, {:g}]  {}\n", p.name, p.default_value, p.min_value,
               p.max_value, p.description);
  }
}

void print_report(const ebike::plugincheck::CheckReport& report) {
  fmt::print("\n{:<30} {:>8} {:>12} {:>12} {:>7} {:>6} {:>6}  {}\n", "scenario", "samples",
             "max|dlaw|Nm", "max|dmot|Nm", "states", "range", "faults", "verdict");
  for (const auto& s : report.scenarios) {
    if (!s.error.empty()) {
      fmt::print("{:<30} {}  FAIL\n", s.scenario, s.error);
      continue;
    }
    fmt::print("{:<30} {:>8} {:>12.3e} {:>12.3e} {:>7} {:>6} {:>6}  {}\n", s.scenario, s.samples,
               s.max_law_error_nm, s.max_motor_error_nm, s.state_mismatches, s.out_of_range,
               s.faults, s.passed(report.tolerance_nm) ? "PASS" : "FAIL");
  }
  for (const auto& e : report.errors) fmt::print("error: {}\n", e);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Checks a strategy plugin: loads it with the daemon's checks, prints its descriptor, and "
      "compares its float and fixed implementations sample by sample over the scenario suite "
      "(float instance + float limiter ride closed-loop; the recorded inputs are replayed into "
      "the fixed instance + fixed limiter). Exit code 0 = PASS, 1 = FAIL.",
      "ebike-plugin-check"};
  fs::path plugin;
  fs::path plugin_dir;
  fs::path scenario_dir = EBIKE_DEFAULT_SCENARIO_DIR;
  double tolerance_nm = 1e-4;
  std::vector<std::string> param_args;
  bool no_snap = false;
  unsigned assist_level = 0;
  app.add_option("plugin", plugin, "plugin file (.so), a path or a name inside --plugin-dir")
      ->required();
  app.add_option("--plugin-dir", plugin_dir,
                 "directory the plugin must resolve inside (default: the plugin file's directory)");
  app.add_option("--scenarios", scenario_dir, "directory of *.toml scenario files")
      ->capture_default_str();
  app.add_option("--tolerance-nm", tolerance_nm, "largest |float - fixed| accepted per sample, N·m")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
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
  CLI11_PARSE(app, argc, argv);

  ebike::plugincheck::CheckOptions options;
  options.scenario_dir = scenario_dir;
  options.tolerance_nm = tolerance_nm;
  options.snap_params = !no_snap;
  options.assist_level = static_cast<std::uint8_t>(assist_level);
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
  fmt::print("\n{} (tolerance {:g} N·m)\n", passed ? "PASS" : "FAIL", tolerance_nm);
  std::fflush(stdout);
  return passed ? 0 : 1;
}
