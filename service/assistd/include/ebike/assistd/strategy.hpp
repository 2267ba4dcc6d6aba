// The strategy seen by the control loop: one live assist law in one numeric, stepped once per
// tick. The daemon's strategies are plugin instances (PluginStrategy, plugin_strategy.hpp); the
// interface exists so that the loop does not depend on how a strategy was made, and so that the
// tests can drive the loop with strategies that misbehave on purpose.
//
// Conventions
// - Units and signs as ebike::law (SI in float; Q formats of ebike::fixed::Numerics in fixed).
// - Drivetrain: a strategy drives either the hub-motor torque drivetrain (step_float/fixed:
//   AssistInput in, motor torque out) or the power-split CVT of seed 002 (step_cvt_*: the
//   estimator's Estimate in, MG1 target speed + MG2 target torque out; signs and formats as
//   ebike/cvt/signals.hpp and ebike/fixed/cvt/signals.hpp). The loop calls only the entry
//   points of its drivetrain; the others default to kFault with a zero command.
// - Control thread: step_*() and reset_*() only; they never allocate, lock, do I/O or throw.
//   A plugin's non-zero return or exception is StrategyStatus::kFault with a zero command.
// - Management thread: construction, destruction, name(), params(). name() and params() are
//   immutable for the instance's life (a parameter change is a new instance, hot-swapped), so
//   the management thread may read them while the loop steps the instance.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "ebike/assistd/drivetrain.hpp"
#include "ebike/fixed/numerics.hpp"
#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/pluginhost/cvt_io.hpp"

namespace ebike::assistd {

// Which core the loop runs: the float reference or the Q-format production core.
enum class Numeric : std::uint8_t { kFloat = 0, kFixed = 1 };

[[nodiscard]] std::string_view to_string(Numeric numeric) noexcept;
[[nodiscard]] std::optional<Numeric> parse_numeric(std::string_view text) noexcept;

enum class StrategyStatus : std::uint8_t { kOk = 0, kFault = 1 };

// One parameter value of an instance, for status (name with its unit, value in SI).
using ParamValues = std::vector<std::pair<std::string, double>>;

class Strategy {
 public:
  virtual ~Strategy() = default;
  Strategy() = default;
  Strategy(const Strategy&) = delete;
  Strategy& operator=(const Strategy&) = delete;

  // Control thread. Only the entry points of numeric() are called.
  virtual StrategyStatus step_float(const law::AssistInput<flt::Numerics>& in,
                                    law::AssistCommand<flt::Numerics>& out) noexcept = 0;
  virtual StrategyStatus step_fixed(const law::AssistInput<fixed::Numerics>& in,
                                    law::AssistCommand<fixed::Numerics>& out) noexcept = 0;
  virtual StrategyStatus reset_float(const law::AssistSeed<flt::Numerics>& seed) noexcept = 0;
  virtual StrategyStatus reset_fixed(const law::AssistSeed<fixed::Numerics>& seed) noexcept = 0;
  // CVT drivetrain (drivetrain() == kCvt). Defaults: kFault with a zero command.
  virtual StrategyStatus step_cvt_float(const pluginhost::CvtInputFloat& /*in*/,
                                        cvt::Command& out) noexcept {
    out = cvt::Command{};
    return StrategyStatus::kFault;
  }
  virtual StrategyStatus step_cvt_fixed(const pluginhost::CvtInputFixed& /*in*/,
                                        fixed::cvt::Command& out) noexcept {
    out = fixed::cvt::Command{};
    return StrategyStatus::kFault;
  }
  virtual StrategyStatus reset_cvt_float(const pluginhost::CvtSeedFloat& /*seed*/) noexcept {
    return StrategyStatus::kFault;
  }
  virtual StrategyStatus reset_cvt_fixed(const pluginhost::CvtSeedFixed& /*seed*/) noexcept {
    return StrategyStatus::kFault;
  }

  // Management thread.
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
  [[nodiscard]] virtual Numeric numeric() const noexcept = 0;
  [[nodiscard]] virtual Drivetrain drivetrain() const noexcept { return Drivetrain::kTorque; }
  [[nodiscard]] virtual const ParamValues& params() const noexcept = 0;
};

}  // namespace ebike::assistd
