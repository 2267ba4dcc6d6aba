// Host side of the strategy plugin ABI (plugins/sdk/include/ebike/plugin/abi.h): loading and
// validating plugin libraries, and strategy instances the control loop can step.
//
// Conventions
// - Management thread: PluginHost::load / create / list may allocate, block and take as long
//   as a plugin's create() takes. Control thread: StrategyInstance::step_* and reset_* only —
//   no allocation, no lock, no I/O, and never throws (a plugin's exception or non-zero return
//   is reported as StepStatus::kFault).
// - A library stays loaded while any StrategyInstance created from it exists (each instance
//   holds a shared reference to its library).
// - Loading is refused, with a message naming expected vs actual, for: a file outside the
//   configured plugin directory, a file or directory writable by group/other users (or not
//   owned by root or the daemon's user), a missing entry symbol, an ABI major other than ours,
//   a struct_size that is too small, larger than EBIKE_PLUGIN_MAX_DESCRIPTOR_SIZE or between the
//   1.0 and 1.1 sizes, an unknown drivetrain, missing callbacks for a declared numeric of the
//   declared drivetrain, callbacks of the other drivetrain, bad names, bad parameter ranges, a
//   duplicate name. A 1.0-sized descriptor is a torque plugin.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "ebike/fixed/numerics.hpp"
#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/pluginhost/cvt_io.hpp"

namespace ebike::pluginhost {

enum class Numeric : std::uint32_t { kFloat = EBIKE_NUMERIC_FLOAT, kFixed = EBIKE_NUMERIC_FIXED };

enum class StepStatus : std::uint8_t { kOk = 0, kFault = 1 };

struct ParamInfo {
  std::string name;
  std::string description;
  double min_value = 0.0;
  double max_value = 0.0;
  double default_value = 0.0;
};

struct PluginInfo {
  std::string name;
  std::string version;
  std::string description;
  std::filesystem::path path;
  std::uint16_t abi_major = 0;
  std::uint16_t abi_minor = 0;
  bool provides_float = false;
  bool provides_fixed = false;
  Drivetrain drivetrain = Drivetrain::kTorque;  // ABI 1.1; every 1.0 plugin is kTorque
  std::vector<ParamInfo> params;
};

class PluginLibrary;  // a dlopen()ed, validated library (detail of the implementation)

// One live instance of a strategy in one numeric.
class StrategyInstance {
 public:
  ~StrategyInstance();
  StrategyInstance(const StrategyInstance&) = delete;
  StrategyInstance& operator=(const StrategyInstance&) = delete;

  // Control thread. A plugin returning non-zero or throwing gives kFault and a zero command.
  StepStatus step(const law::AssistInput<flt::Numerics>& in,
                  law::AssistCommand<flt::Numerics>& out) noexcept;
  StepStatus step(const law::AssistInput<fixed::Numerics>& in,
                  law::AssistCommand<fixed::Numerics>& out) noexcept;
  StepStatus reset(const law::AssistSeed<flt::Numerics>& seed) noexcept;
  StepStatus reset(const law::AssistSeed<fixed::Numerics>& seed) noexcept;
  // CVT drivetrain (info().drivetrain == kCvt; on a torque plugin these return kFault with a
  // zero command). Same fault rules as above.
  StepStatus step_cvt(const CvtInputFloat& in, cvt::Command& out) noexcept;
  StepStatus step_cvt(const CvtInputFixed& in, fixed::cvt::Command& out) noexcept;
  StepStatus reset_cvt(const CvtSeedFloat& seed) noexcept;
  StepStatus reset_cvt(const CvtSeedFixed& seed) noexcept;

  [[nodiscard]] const PluginInfo& info() const noexcept;
  [[nodiscard]] Numeric numeric() const noexcept { return numeric_; }
  [[nodiscard]] const std::vector<double>& param_values() const noexcept { return params_; }

 private:
  friend class PluginHost;
  StrategyInstance(std::shared_ptr<const PluginLibrary> library, Numeric numeric, void* handle,
                   std::vector<double> params) noexcept;
  [[nodiscard]] bool is_torque() const noexcept;
  std::shared_ptr<const PluginLibrary> library_;
  Numeric numeric_;
  void* handle_;
  std::vector<double> params_;
};

struct HostError {
  std::string message;
};

template <class T>
using Result = std::variant<T, HostError>;

class PluginHost {
 public:
  // Plugins load only from this directory (checked when loading, not only here).
  explicit PluginHost(std::filesystem::path plugin_dir);
  ~PluginHost();
  PluginHost(const PluginHost&) = delete;
  PluginHost& operator=(const PluginHost&) = delete;

  // Loads one library by file name (inside the plugin directory) or path (must resolve inside
  // it). Returns the plugin's name. A relative path is relative to the plugin directory, not
  // to the working directory. Loading a file that is already loaded returns its name again.
  Result<std::string> load(const std::filesystem::path& file);
  // Loads every *.so in the plugin directory; returns one error per refused file.
  std::vector<HostError> load_all();

  [[nodiscard]] std::vector<PluginInfo> list() const;
  [[nodiscard]] const PluginInfo* find(std::string_view name) const;

  // Creates an instance; parameters not named keep their defaults; an unknown name or an
  // out-of-range value is an error naming the parameter and its range.
  Result<std::unique_ptr<StrategyInstance>> create(
      std::string_view name, Numeric numeric,
      const std::map<std::string, double, std::less<>>& params = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ebike::pluginhost
