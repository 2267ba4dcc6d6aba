// A plugin instance (pluginhost::StrategyInstance) as the control loop's Strategy.
//
// Conventions
// - Management thread: make_plugin_strategy (PluginHost::create may take as long as the
//   plugin's create() takes: seconds are fine, the loop does not wait for it).
// - Control thread: the step/reset forwarders, which add nothing but the status mapping.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <variant>

#include "ebike/assistd/strategy.hpp"
#include "ebike/pluginhost/plugin_host.hpp"

namespace ebike::assistd {

class PluginStrategy final : public Strategy {
 public:
  explicit PluginStrategy(std::unique_ptr<pluginhost::StrategyInstance> instance);

  StrategyStatus step_float(const law::AssistInput<flt::Numerics>& in,
                            law::AssistCommand<flt::Numerics>& out) noexcept override;
  StrategyStatus step_fixed(const law::AssistInput<fixed::Numerics>& in,
                            law::AssistCommand<fixed::Numerics>& out) noexcept override;
  StrategyStatus reset_float(const law::AssistSeed<flt::Numerics>& seed) noexcept override;
  StrategyStatus reset_fixed(const law::AssistSeed<fixed::Numerics>& seed) noexcept override;
  StrategyStatus step_cvt_float(const pluginhost::CvtInputFloat& in,
                                cvt::Command& out) noexcept override;
  StrategyStatus step_cvt_fixed(const pluginhost::CvtInputFixed& in,
                                fixed::cvt::Command& out) noexcept override;
  StrategyStatus reset_cvt_float(const pluginhost::CvtSeedFloat& seed) noexcept override;
  StrategyStatus reset_cvt_fixed(const pluginhost::CvtSeedFixed& seed) noexcept override;

  [[nodiscard]] std::string_view name() const noexcept override { return name_; }
  [[nodiscard]] Numeric numeric() const noexcept override { return numeric_; }
  [[nodiscard]] Drivetrain drivetrain() const noexcept override { return drivetrain_; }
  [[nodiscard]] const ParamValues& params() const noexcept override { return params_; }

 private:
  std::unique_ptr<pluginhost::StrategyInstance> instance_;
  std::string name_;
  Numeric numeric_;
  Drivetrain drivetrain_;
  ParamValues params_;
};

[[nodiscard]] constexpr pluginhost::Numeric to_host(Numeric numeric) noexcept {
  return numeric == Numeric::kFixed ? pluginhost::Numeric::kFixed : pluginhost::Numeric::kFloat;
}

// Creates an instance of `strategy` through the host. On failure: the host's message.
[[nodiscard]] std::variant<std::unique_ptr<Strategy>, std::string> make_plugin_strategy(
    pluginhost::PluginHost& host, std::string_view strategy, Numeric numeric,
    const std::map<std::string, double, std::less<>>& params);

}  // namespace ebike::assistd
