// Scenario files: TOML → ebike::sim::Scenario.
//
// Conventions
// - Units as in the key names (SI; slopes in degrees in the file, radians in the Scenario).
// - Strict: unknown keys, wrong types and out-of-range values are errors. The first error
//   is returned; it names the file, the line (and column) and the dotted field path.
// - Never exits, never throws to the caller.
#pragma once

#include "ebike/sim/scenario.hpp"

#include <filesystem>
#include <string>
#include <string_view>
#include <variant>

namespace ebike::scenario {

struct LoadError {
  std::string file;
  unsigned line = 0;  // 1-based; 0 when unknown (e.g. the file cannot be opened)
  unsigned column = 0;
  std::string field;  // dotted path, e.g. "rider.mean_torque_nm" or "road.slope_deg[2]"
  std::string message;
  // "file:line:column: field: message"
  [[nodiscard]] std::string to_string() const;
};

class LoadResult {
 public:
  LoadResult(sim::Scenario s) : v_(std::move(s)) {}  // NOLINT: implicit on purpose
  LoadResult(LoadError e) : v_(std::move(e)) {}      // NOLINT
  [[nodiscard]] bool ok() const noexcept { return v_.index() == 0; }
  [[nodiscard]] const sim::Scenario& scenario() const { return std::get<0>(v_); }
  [[nodiscard]] const LoadError& error() const { return std::get<1>(v_); }

 private:
  std::variant<sim::Scenario, LoadError> v_;
};

[[nodiscard]] LoadResult load_scenario_file(const std::filesystem::path& path);
// source_name is used in errors in place of a file name.
[[nodiscard]] LoadResult parse_scenario(std::string_view toml_text, std::string_view source_name);

}  // namespace ebike::scenario
