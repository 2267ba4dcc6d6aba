// The daemon's configuration: one TOML file (assistd.toml, documented in docs/daemon.md),
// then the command-line flags of main.cpp on top of it.
//
// Conventions
// - Strict: unknown keys, wrong types and out-of-range values are errors; the first error is
//   returned and names the file, line, column and dotted key ("loop.period_us").
// - Units in the key names (µs, s, N·m, m/s …), as everywhere else.
// - Management thread only; never throws to the caller.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include "ebike/assistd/backends.hpp"
#include "ebike/assistd/control_loop.hpp"
#include "ebike/assistd/strategy.hpp"
#include "ebike/float/conditioning/torque_sensor.hpp"

namespace ebike::assistd {

// The build's default numeric: fixed for production builds (EBIKE_FIXED_POINT=ON), float
// otherwise. The shipped assistd.toml selects fixed explicitly.
[[nodiscard]] constexpr Numeric default_numeric() noexcept {
#if defined(EBIKE_ASSISTD_DEFAULT_FIXED) && EBIKE_ASSISTD_DEFAULT_FIXED
  return Numeric::kFixed;
#else
  return Numeric::kFloat;
#endif
}

struct DaemonConfig {
  std::filesystem::path plugin_dir = "/usr/lib/ebike/plugins";
  std::string strategy = "proportional";
  std::map<std::string, double, std::less<>> strategy_params;  // [strategy.params]
  std::string fallback = "noassist";
  std::filesystem::path socket = "/run/assistd/assistd.sock";
  double duration_s = 0.0;              // > 0: run this long, then shut down (tests, demos)
  LoopConfig loop{};                    // loop.*, limiter.*, assist_level, numeric
  BackendConfig backend{};              // backend.*
  std::filesystem::path telemetry_csv;  // empty: no CSV log
  std::size_t subscriber_capacity = 8192;
  // [conditioning.torque_sensor]: the torque sensor and ADC front end in volts, from which
  // the stage's count thresholds and calibration table are derived (resolve_conditioning).
  // Not given: the backend's own sensor (the simulator's) or else the product default.
  flt::TorqueSensorSpec torque_sensor = flt::product_torque_sensor();
  bool torque_sensor_set = false;

  DaemonConfig() { loop.numeric = default_numeric(); }
};

struct ConfigError {
  std::string file;
  unsigned line = 0;  // 1-based; 0 when unknown
  unsigned column = 0;
  std::string key;  // dotted path: "loop.period_us"
  std::string message;
  // "file:line:column: key: message"
  [[nodiscard]] std::string to_string() const;
};

using ConfigResult = std::variant<DaemonConfig, ConfigError>;

[[nodiscard]] ConfigResult load_config_file(const std::filesystem::path& path);
// source_name is used in errors in place of a file name. Keys absent keep DaemonConfig{}.
[[nodiscard]] ConfigResult parse_config(std::string_view toml_text, std::string_view source_name);
// Checks the cross-key rules (after the command line): ranges, backend names, the
// conditioning parameters as the stage will see them. Empty = fine.
[[nodiscard]] std::string validate(const DaemonConfig& config);

// The conditioning stage's parameters: config.loop.conditioning with the torque-sensor fields
// derived from [conditioning.torque_sensor] if given, else from `backend_sensor` (what the
// backend says its counts are, e.g. the simulator's Ho lab ADC), else from the product
// default. Error text (key: why) when the result is not usable; empty = fine.
[[nodiscard]] std::string resolve_conditioning(
    const DaemonConfig& config, const std::optional<flt::TorqueSensorSpec>& backend_sensor,
    law::ConditioningParams<flt::Numerics>& out);

}  // namespace ebike::assistd
