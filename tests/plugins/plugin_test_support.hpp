// Shared helpers of the plugin tests: where the plugins are built, temporary plugin
// directories with controlled permissions, input sequences, and unwrapping a host result.
//
// Conventions: paths come from tests/plugins/plugins_tests.cmake (compile definitions);
// TempDir is created 0755 and removed with everything in it.
#pragma once

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/pluginhost/plugin_host.hpp"

namespace ebike::plugintest {

namespace fs = std::filesystem;

inline const fs::path kPluginDir = EBIKE_PLUGIN_DIR;
inline const fs::path kBadPluginDir = EBIKE_BAD_PLUGIN_DIR;

// The value of a plugin-host result; a HostError fails the test (with its message) and gives T{}.
template <class T>
T take(pluginhost::Result<T> r) {
  if (auto* e = std::get_if<pluginhost::HostError>(&r)) {
    ADD_FAILURE() << e->message;
    return T{};
  }
  return std::move(std::get<T>(r));
}

inline fs::path builtin_file(std::string_view name) {
  return kPluginDir / ("libebike_strategy_" + std::string(name) + ".so");
}
inline fs::path bad_file(std::string_view kind) {
  return kBadPluginDir / ("lib" + std::string(kind) + ".so");
}

// The refusal message of loading `kind` from the bad-plugin directory ("" when it loaded).
inline std::string refusal(pluginhost::PluginHost& host, std::string_view kind) {
  auto r = host.load(bad_file(kind));
  return std::holds_alternative<pluginhost::HostError>(r)
             ? std::get<pluginhost::HostError>(r).message
             : std::string();
}

inline void expect_contains(const std::string& message, const std::string& part) {
  EXPECT_NE(message.find(part), std::string::npos)
      << "message: " << message << "\nexpected: " << part;
}

class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "ebike-plugin-test-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
    fs::permissions(path_, fs::perms(0755));
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const fs::path& path() const noexcept { return path_; }

 private:
  fs::path path_;
};

// Copies a plugin into `dir` with the given mode; returns the copy's path.
inline fs::path copy_plugin(const fs::path& from, const fs::path& dir, unsigned mode = 0755) {
  const fs::path to = dir / from.filename();
  fs::copy_file(from, to, fs::copy_options::overwrite_existing);
  fs::permissions(to, fs::perms(mode));
  return to;
}

// A varied ride in float numerics: pedal torque as a rectified sine over the crank angle,
// changing cadence and speed, every assist level, a walk window, a brake tap, a backpedal
// stretch and a standstill.
inline std::vector<law::AssistInput<flt::Numerics>> varied_inputs(std::size_t ticks = 6000) {
  std::vector<law::AssistInput<flt::Numerics>> out;
  out.reserve(ticks);
  double angle_rad = 0.0;
  constexpr double kTwoPi = 6.283185307179586;
  for (std::size_t i = 0; i < ticks; ++i) {
    const double t = static_cast<double>(i) * 1e-3;
    double cadence = 3.0 + 2.0 * std::sin(0.7 * t);
    if (i > 4000 && i < 4400) cadence = -1.5;  // backpedalling
    if (i > 4800 && i < 5400) cadence = 0.0;   // standstill
    angle_rad = std::fmod(angle_rad + cadence * 1e-3 + kTwoPi, kTwoPi);
    law::AssistInput<flt::Numerics> in{};
    in.pedal_torque_nm = 35.0 * std::abs(std::sin(angle_rad)) + 2.0 * std::sin(13.0 * t);
    in.crank_angle = angle_rad;
    in.cadence_rad_s = cadence;
    in.wheel_speed_mps = 0.5 + 6.0 * (1.0 - std::exp(-t / 2.0));
    in.dt_s = 1e-3;
    in.assist_level = static_cast<std::uint8_t>((i / 700) % 6);
    in.walk = i > 3000 && i < 3300;
    in.brake = i > 3500 && i < 3550;
    out.push_back(in);
  }
  return out;
}

}  // namespace ebike::plugintest
