// assistctl: command-line client of assistd's control socket (docs/control-protocol.md).
//
// Conventions
// - One subcommand per protocol command; --json prints the daemon's reply lines as they are,
//   otherwise the result is printed for a human.
// - Exit status: 0 success, 1 the daemon answered with an error, 2 usage error, 3 the daemon
//   could not be reached or did not answer (not running, permission, timeout, closed).
// - Errors go to stderr, prefixed "assistctl: ".

#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "ebike/assistd/control_client.hpp"
#include "ebike/assistd/control_socket.hpp"

namespace {

using ebike::assistd::ControlClient;
using ebike::assistd::ControlClientError;
using nlohmann::json;

constexpr int kExitOk = 0;
constexpr int kExitRefused = 1;
constexpr int kExitUsage = 2;
constexpr int kExitUnreachable = 3;

struct Options {
  std::string socket = ebike::assistd::kDefaultControlSocketPath;
  bool raw_json = false;
  int timeout_ms = 5000;
};

// Thrown by argument checks that CLI11 cannot express (k=v pairs).
struct UsageError {
  std::string message;
};

std::string scalar_text(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  return v.dump(-1, ' ', false, json::error_handler_t::replace);
}

bool is_scalar_list(const json& v) {
  if (!v.is_array()) return false;
  for (const json& e : v) {
    if (e.is_structured()) return false;
  }
  return true;
}

// Human form of a result: "key: value" lines, nested objects indented, lists of scalars joined.
void print_tree(const json& v, int indent) {
  const std::string pad(static_cast<std::size_t>(indent) * 2, ' ');
  if (v.is_object()) {
    for (const auto& [key, value] : v.items()) {
      if (value.is_object() && !value.empty()) {
        fmt::print("{}{}:\n", pad, key);
        print_tree(value, indent + 1);
      } else if (value.is_array() && !is_scalar_list(value)) {
        fmt::print("{}{}:\n", pad, key);
        print_tree(value, indent + 1);
      } else if (value.is_structured() && value.empty()) {
        fmt::print("{}{}: (none)\n", pad, key);
      } else if (value.is_array()) {
        std::string joined;
        for (const json& e : value) joined += (joined.empty() ? "" : ", ") + scalar_text(e);
        fmt::print("{}{}: {}\n", pad, key, joined);
      } else {
        fmt::print("{}{}: {}\n", pad, key, scalar_text(value));
      }
    }
  } else if (v.is_array()) {
    for (const json& e : v) {
      if (e.is_structured()) {
        fmt::print("{}-\n", pad);
        print_tree(e, indent + 1);
      } else {
        fmt::print("{}- {}\n", pad, scalar_text(e));
      }
    }
  } else if (!v.is_null()) {
    fmt::print("{}{}\n", pad, scalar_text(v));
  }
}

void print_plugins(const json& result) {
  const json& list = result.is_object() && result.contains("plugins") ? result["plugins"] : result;
  if (!list.is_array()) {
    print_tree(result, 0);
    return;
  }
  if (list.empty()) fmt::print("no plugins\n");
  for (const json& p : list) {
    if (!p.is_object() || !p.contains("name")) {
      print_tree(json::array({p}), 0);
      continue;
    }
    fmt::print("{}\n", scalar_text(p["name"]));
    json rest = p;
    rest.erase("name");
    print_tree(rest, 1);
  }
}

std::map<std::string, double, std::less<>> parse_params(const std::vector<std::string>& pairs) {
  std::map<std::string, double, std::less<>> params;
  for (const std::string& pair : pairs) {
    const auto eq = pair.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == pair.size()) {
      throw UsageError{"--param \"" + pair + "\" is not NAME=VALUE"};
    }
    const std::string_view text = std::string_view(pair).substr(eq + 1);
    double value = 0.0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(value)) {
      throw UsageError{"--param \"" + pair + "\": \"" + std::string(text) +
                       "\" is not a finite number"};
    }
    params[pair.substr(0, eq)] = value;
  }
  return params;
}

// One request, one reply: prints it (raw or through `human`) and returns the exit status.
template <class Human>
int run_request(const Options& options, json request, Human human) {
  ControlClient client(options.socket);
  const json reply =
      client.request(std::move(request), std::chrono::milliseconds(options.timeout_ms));
  if (options.raw_json)
    fmt::print("{}\n", reply.dump(-1, ' ', false, json::error_handler_t::replace));
  if (!reply.value("ok", false)) {
    fmt::print(stderr, "assistctl: daemon refused: {}\n",
               reply.contains("error") ? scalar_text(reply["error"]) : std::string("(no reason)"));
    return kExitRefused;
  }
  if (!options.raw_json) human(reply.contains("result") ? reply["result"] : json());
  return kExitOk;
}

std::string fixed(double v, int decimals) { return fmt::format("{:.{}f}", v, decimals); }

int watch(const Options& options, std::uint64_t count, std::uint64_t decimate, double rate_hz) {
  ControlClient client(options.socket);
  json request{{"cmd", "subscribe"}};
  if (decimate > 1) request["decimate"] = decimate;
  if (rate_hz > 0.0) request["max_rate_hz"] = rate_hz;
  const json reply = client.request(request, std::chrono::milliseconds(options.timeout_ms));
  if (!reply.value("ok", false)) {
    if (options.raw_json) fmt::print("{}\n", reply.dump());
    fmt::print(stderr, "assistctl: daemon refused: {}\n",
               scalar_text(reply.value("error", json())));
    return kExitRefused;
  }
  if (!options.raw_json) {
    // mg1_cap (last, so the older columns keep their places): a CVT record's MG1 torque cap and
    // its state (docs/daemon.md "Telemetry"), "-" on the torque drivetrain.
    fmt::print("{:>10} {:>10} {:>8} {:>8} {:>7} {:>8} {:>8} {:>6} {:>5} {:>4} {:>14}\n", "cycle",
               "time_s", "pedal_Nm", "cad_r/s", "v_m/s", "strat_Nm", "motor_Nm", "faults", "level",
               "gen", "mg1_cap");
  }
  std::uint64_t shown = 0;
  std::uint64_t dropped_reported = 0;
  while (count == 0 || shown < count) {
    // No deadline on telemetry: a stopped bike may legitimately send nothing for a while.
    const std::optional<std::string> line = client.read_line(std::chrono::hours(1));
    if (!line) continue;
    json message = json::parse(*line, nullptr, false);
    if (message.is_discarded() || !message.is_object() || !message.contains("telemetry")) continue;
    const std::uint64_t dropped = message.value("dropped", std::uint64_t{0});
    if (dropped > dropped_reported) {
      fmt::print(stderr, "assistctl: {} records dropped so far (this client is not keeping up)\n",
                 dropped);
      dropped_reported = dropped;
    }
    ++shown;
    if (options.raw_json) {
      fmt::print("{}\n", *line);
    } else {
      const json& t = message["telemetry"];
      std::string cap = "-";
      if (t.contains("cvt") && t["cvt"].is_object()) {
        const json& c = t["cvt"];
        cap = fixed(c.value("mg1_torque_cap_nm", 0.0), 2) + "/" +
              c.value("mg1_torque_cap_state", std::string("?"));
      }
      fmt::print("{:>10} {:>10} {:>8} {:>8} {:>7} {:>8} {:>8} {:>#6x} {:>5} {:>4} {:>14}\n",
                 t.value("cycle", std::uint64_t{0}),
                 fixed(static_cast<double>(t.value("time_us", std::uint64_t{0})) * 1e-6, 3),
                 fixed(t.value("pedal_torque_nm", 0.0), 2), fixed(t.value("cadence_rad_s", 0.0), 2),
                 fixed(t.value("wheel_speed_mps", 0.0), 2),
                 fixed(t.value("strategy_torque_nm", 0.0), 2),
                 fixed(t.value("motor_torque_nm", 0.0), 2), t.value("fault_bits", std::uint32_t{0}),
                 t.value("assist_level", 0), t.value("strategy_generation", std::uint32_t{0}), cap);
    }
    std::fflush(stdout);
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"assistctl: control the e-bike assist daemon (assistd) through its control socket"};
  Options options;
  // Set before adding subcommands: they inherit it, so global options may follow the subcommand.
  app.fallthrough();
  app.add_option("--socket,-s", options.socket, "Control socket path")
      ->envname("ASSISTD_SOCKET")
      ->capture_default_str();
  app.add_flag("--json", options.raw_json, "Print the daemon's raw JSON reply lines");
  app.add_option("--timeout-ms", options.timeout_ms, "How long to wait for a reply")
      ->check(CLI::Range(1, 600'000))
      ->capture_default_str();

  auto* status = app.add_subcommand("status", "Show the daemon's state");
  auto* plugins = app.add_subcommand("plugins", "List loaded plugins and their strategies");
  std::string file;
  auto* load = app.add_subcommand("load", "Load a plugin library from the plugin directory");
  load->add_option("FILE", file, "Library file name (in the daemon's plugin directory)")
      ->required();
  std::string strategy;
  std::vector<std::string> param_pairs;
  auto* switch_cmd =
      app.add_subcommand("switch", "Switch to a strategy (hot swap at a cycle boundary)");
  switch_cmd->add_option("NAME", strategy, "Strategy name")->required();
  switch_cmd->add_option("--param,-p", param_pairs, "Parameter override NAME=VALUE (repeatable)");
  std::string param_name;
  double param_value = 0.0;
  auto* set = app.add_subcommand("set", "Set one parameter of the running strategy");
  set->add_option("NAME", param_name, "Parameter name")->required();
  set->add_option("VALUE", param_value, "New value (a number)")->required();
  int level = 0;
  auto* level_cmd = app.add_subcommand("level", "Set the assist level");
  level_cmd->add_option("N", level, "Assist level")->required();
  auto* reset = app.add_subcommand("reset-fault", "Clear a latched fault");
  std::uint64_t count = 0;
  std::uint64_t decimate = 1;
  double rate_hz = 0.0;
  auto* watch_cmd = app.add_subcommand("watch", "Stream telemetry records");
  watch_cmd->add_option("--count,-n", count, "Stop after N records (0: until interrupted)")
      ->capture_default_str();
  watch_cmd->add_option("--decimate", decimate, "Send every Nth record")
      ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{1'000'000}));
  watch_cmd->add_option("--rate", rate_hz, "At most this many records per second (record time)")
      ->check(CLI::PositiveNumber);
  auto* shutdown = app.add_subcommand("shutdown", "Stop the daemon (motor torque to zero first)");
  app.require_subcommand(1);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }

  try {
    if (*status)
      return run_request(options, {{"cmd", "status"}}, [](const json& r) { print_tree(r, 0); });
    if (*plugins) return run_request(options, {{"cmd", "list_plugins"}}, print_plugins);
    if (*load) {
      return run_request(options, {{"cmd", "load"}, {"file", file}}, [&](const json& r) {
        fmt::print("loaded {}\n", file);
        print_tree(r, 1);
      });
    }
    if (*switch_cmd) {
      json request{{"cmd", "switch"}, {"strategy", strategy}};
      if (!param_pairs.empty()) request["params"] = parse_params(param_pairs);
      return run_request(options, request, [&](const json& r) {
        fmt::print("switched to {}\n", strategy);
        print_tree(r, 1);
      });
    }
    if (*set) {
      return run_request(options,
                         {{"cmd", "set_param"}, {"name", param_name}, {"value", param_value}},
                         [&](const json& r) {
                           fmt::print("{} = {}\n", param_name, param_value);
                           print_tree(r, 1);
                         });
    }
    if (*level_cmd) {
      return run_request(options, {{"cmd", "set_assist_level"}, {"level", level}},
                         [&](const json& r) {
                           fmt::print("assist level {}\n", level);
                           print_tree(r, 1);
                         });
    }
    if (*reset) {
      return run_request(options, {{"cmd", "reset_fault"}}, [](const json& r) {
        fmt::print("fault reset\n");
        print_tree(r, 1);
      });
    }
    if (*watch_cmd) return watch(options, count, decimate, rate_hz);
    if (*shutdown) {
      return run_request(options, {{"cmd", "shutdown"}}, [](const json& r) {
        fmt::print("daemon shutting down\n");
        print_tree(r, 1);
      });
    }
  } catch (const UsageError& e) {
    fmt::print(stderr, "assistctl: {}\n", e.message);
    return kExitUsage;
  } catch (const ControlClientError& e) {
    fmt::print(stderr, "assistctl: {}\n", e.what());
    return kExitUnreachable;
  } catch (const std::exception& e) {
    fmt::print(stderr, "assistctl: {}\n", e.what());
    return kExitUnreachable;
  }
  return kExitUsage;
}
