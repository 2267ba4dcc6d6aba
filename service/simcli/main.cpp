// ebike-sim: runs scenario × law(s) × numeric through the bike simulator and prints Ho et
// al.'s ride metrics per run (Tables 3-4), rider and battery energy; optionally CSV traces.
#include <fmt/core.h>
#include <fmt/os.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "ebike/harness/run.hpp"
#include "ebike/scenario/load.hpp"

namespace {

using ebike::harness::NumericKind;

struct Options {
  std::vector<std::string> scenario_files;
  std::string laws = "all";
  std::string numeric = "both";
  std::string csv_dir;
  int assist_level = -1;
  double target_wheel_speed_rad_s = 15.0;
  double ripple_window_s = 5.0;
  bool no_limiter = false;
};

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::string item;
  for (char c : text) {
    if (c == ',') {
      if (!item.empty()) out.push_back(item);
      item.clear();
    } else {
      item.push_back(c);
    }
  }
  if (!item.empty()) out.push_back(item);
  return out;
}

std::string fmt_optional(const std::optional<double>& v) {
  return v ? fmt::format("{:.2f}", *v) : "-";
}

void write_csv(const std::filesystem::path& path, const ebike::harness::RunResult& run) {
  auto out = fmt::output_file(path.string());
  out.print(
      "time_s,pedal_torque_meas_nm,crank_angle_rad,cadence_rad_s,wheel_speed_meas_mps,brake,walk,"
      "assist_level,law_torque_nm,motor_command_nm,fault_bits,limiter_state,pedal_torque_nm,"
      "motor_torque_nm,wheel_speed_rad_s,wheel_accel_rad_s2,speed_mps,distance_m,rider_energy_j,"
      "battery_energy_j\n");
  for (const auto& t : run.ticks) {
    out.print(
        "{:.4f},{:.5f},{:.5f},{:.5f},{:.5f},{:d},{:d},{},{:.5f},{:.5f},{},{},{:.5f},{:.5f},{:.5f},{"
        ":.5f},{:.5f},{:.4f},{:.3f},{:.3f}\n",
        t.truth.time_s, t.input.pedal_torque_nm, t.input.crank_angle, t.input.cadence_rad_s,
        t.input.wheel_speed_mps, t.input.brake, t.input.walk, t.input.assist_level,
        t.output.law_torque_nm, t.output.motor_torque_nm, ebike::law::to_bits(t.output.faults),
        static_cast<int>(t.output.state), t.truth.pedal_torque_nm, t.truth.motor_torque_nm,
        t.truth.wheel_speed_rad_s, t.truth.wheel_accel_rad_s2, t.truth.speed_mps,
        t.truth.distance_m, t.truth.rider_energy_j, t.truth.battery_energy_j);
  }
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  CLI::App app{
      "ebike-sim: ride a simulated hub-motor e-bike with each assist law, in float and/or fixed\n"
      "point, and print Ho et al.'s metrics (mean/max pedal and motor torque, speed and\n"
      "acceleration ripple, mean speed and acceleration, time to a target wheel speed) with the\n"
      "rider's and the battery's energy. Scenario files are TOML (docs/scenarios.md)."};
  app.add_option("-s,--scenario", opt.scenario_files, "Scenario file(s) (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  const auto names = ebike::harness::law_names();
  std::string law_help = "Comma-separated laws, or 'all'. Laws:";
  for (auto n : names) law_help += " " + std::string(n);
  app.add_option("-l,--law", opt.laws, law_help)->default_val("all");
  app.add_option("-n,--numeric", opt.numeric, "float, fixed or both")
      ->check(CLI::IsMember({"float", "fixed", "both"}))
      ->default_val("both");
  app.add_option("--assist-level", opt.assist_level,
                 "Override the scenario's assist level for the whole run (0-5)")
      ->check(CLI::Range(0, static_cast<int>(ebike::law::kMaxAssistLevel)));
  app.add_option("--target-speed", opt.target_wheel_speed_rad_s,
                 "Wheel speed for the time-to-target metric, rad/s (Ho Table 4: 15)")
      ->check(CLI::PositiveNumber)
      ->default_val(15.0);
  app.add_option("--ripple-window", opt.ripple_window_s, "Trailing window of the ripple metrics, s")
      ->check(CLI::PositiveNumber)
      ->default_val(5.0);
  app.add_flag(
      "--no-limiter", opt.no_limiter,
      "Send the law's command straight to the simulated motor, without the safety limiter, "
      "as in Ho et al.'s open-loop study (simulation only: assistd has no such switch)");
  app.add_option("--csv", opt.csv_dir,
                 "Write one CSV trace per run into this directory (created if missing)");
  CLI11_PARSE(app, argc, argv);

  std::vector<std::string> laws;
  if (opt.laws == "all") {
    for (auto n : names) laws.emplace_back(n);
  } else {
    laws = split(opt.laws);
    for (const auto& l : laws) {
      if (std::find(names.begin(), names.end(), l) == names.end()) {
        fmt::print(stderr, "ebike-sim: unknown law '{}' (try --help for the list)\n", l);
        return 2;
      }
    }
    if (laws.empty()) {
      fmt::print(stderr, "ebike-sim: --law names no law\n");
      return 2;
    }
  }
  std::vector<NumericKind> numerics;
  if (opt.numeric != "fixed") numerics.push_back(NumericKind::Float);
  if (opt.numeric != "float") numerics.push_back(NumericKind::Fixed);

  if (!opt.csv_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(opt.csv_dir, ec);
    if (ec) {
      fmt::print(stderr, "ebike-sim: cannot create CSV directory '{}': {}\n", opt.csv_dir,
                 ec.message());
      return 1;
    }
  }

  ebike::eval::MetricsOptions metrics_options;
  metrics_options.target_wheel_speed_rad_s = opt.target_wheel_speed_rad_s;
  metrics_options.ripple_window_s = opt.ripple_window_s;

  for (const auto& file : opt.scenario_files) {
    const auto loaded = ebike::scenario::load_scenario_file(file);
    if (!loaded.ok()) {
      fmt::print(stderr, "ebike-sim: {}\n", loaded.error().to_string());
      return 1;
    }
    ebike::sim::Scenario scenario = loaded.scenario();
    if (opt.assist_level >= 0) {
      scenario.events.assist_level = {{0.0, static_cast<std::uint8_t>(opt.assist_level)}};
    }
    auto config = ebike::harness::configure_for(scenario, ebike::harness::default_chain_config());
    config.apply_limiter = !opt.no_limiter;
    fmt::print("scenario {} ({}, {:.0f} s at dt {:g} s)\n", scenario.name, file,
               scenario.duration_s, scenario.dt_s);
    fmt::print(
        "{:<13} {:<5} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9}\n",
        "law", "num", "Tp_mean", "Tp_max", "Tm_mean", "Tm_max", "w_rippl", "w_mean", "a_rippl",
        "a_mean", "t_target", "dist_m", "rider_kJ", "batt_kJ");
    for (const auto& law : laws) {
      for (NumericKind numeric : numerics) {
        auto chain = ebike::harness::make_chain(law, numeric, config);
        const auto run = ebike::harness::run_closed_loop(scenario, *chain, metrics_options);
        const auto& m = run.metrics;
        fmt::print(
            "{:<13} {:<5} {:7.2f} {:7.2f} {:7.2f} {:7.2f} {:8.3f} {:8.2f} {:8.3f} {:8.3f} {:>8} "
            "{:8.1f} {:9.2f} {:9.2f}\n",
            law, ebike::harness::to_string(numeric), m.mean_pedal_torque_nm, m.max_pedal_torque_nm,
            m.mean_motor_torque_nm, m.max_motor_torque_nm, m.speed_ripple_rad_s, m.mean_speed_rad_s,
            m.accel_ripple_rad_s2, m.mean_accel_rad_s2, fmt_optional(m.time_to_target_s),
            m.distance_m, m.rider_energy_j / 1000.0, m.battery_energy_j / 1000.0);
        if (!opt.csv_dir.empty()) {
          const auto path =
              std::filesystem::path(opt.csv_dir) /
              fmt::format("{}_{}_{}.csv", scenario.name, law, ebike::harness::to_string(numeric));
          try {
            write_csv(path, run);
          } catch (const std::exception& e) {
            fmt::print(stderr, "ebike-sim: cannot write '{}': {}\n", path.string(), e.what());
            return 1;
          }
        }
      }
    }
    fmt::print("\n");
  }
  return 0;
}
