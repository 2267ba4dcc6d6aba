#include "ebike/assistd/plugin_strategy.hpp"

namespace ebike::assistd {

namespace {
constexpr StrategyStatus from_host(pluginhost::StepStatus s) noexcept {
  return s == pluginhost::StepStatus::kOk ? StrategyStatus::kOk : StrategyStatus::kFault;
}
}  // namespace

PluginStrategy::PluginStrategy(std::unique_ptr<pluginhost::StrategyInstance> instance)
    : instance_(std::move(instance)),
      name_(instance_->info().name),
      numeric_(instance_->numeric() == pluginhost::Numeric::kFixed ? Numeric::kFixed
                                                                   : Numeric::kFloat),
      drivetrain_(instance_->info().drivetrain) {
  const auto& infos = instance_->info().params;
  const auto& values = instance_->param_values();
  for (std::size_t i = 0; i < infos.size() && i < values.size(); ++i)
    params_.emplace_back(infos[i].name, values[i]);
}

StrategyStatus PluginStrategy::step_float(const law::AssistInput<flt::Numerics>& in,
                                          law::AssistCommand<flt::Numerics>& out) noexcept {
  return from_host(instance_->step(in, out));
}
StrategyStatus PluginStrategy::step_fixed(const law::AssistInput<fixed::Numerics>& in,
                                          law::AssistCommand<fixed::Numerics>& out) noexcept {
  return from_host(instance_->step(in, out));
}
StrategyStatus PluginStrategy::reset_float(const law::AssistSeed<flt::Numerics>& seed) noexcept {
  return from_host(instance_->reset(seed));
}
StrategyStatus PluginStrategy::reset_fixed(const law::AssistSeed<fixed::Numerics>& seed) noexcept {
  return from_host(instance_->reset(seed));
}

StrategyStatus PluginStrategy::step_cvt_float(const pluginhost::CvtInputFloat& in,
                                              cvt::Command& out) noexcept {
  return from_host(instance_->step_cvt(in, out));
}
StrategyStatus PluginStrategy::step_cvt_fixed(const pluginhost::CvtInputFixed& in,
                                              fixed::cvt::Command& out) noexcept {
  return from_host(instance_->step_cvt(in, out));
}
StrategyStatus PluginStrategy::reset_cvt_float(const pluginhost::CvtSeedFloat& seed) noexcept {
  return from_host(instance_->reset_cvt(seed));
}
StrategyStatus PluginStrategy::reset_cvt_fixed(const pluginhost::CvtSeedFixed& seed) noexcept {
  return from_host(instance_->reset_cvt(seed));
}

std::variant<std::unique_ptr<Strategy>, std::string> make_plugin_strategy(
    pluginhost::PluginHost& host, std::string_view strategy, Numeric numeric,
    const std::map<std::string, double, std::less<>>& params) {
  auto made = host.create(strategy, to_host(numeric), params);
  if (auto* error = std::get_if<pluginhost::HostError>(&made)) return error->message;
  return std::unique_ptr<Strategy>(std::make_unique<PluginStrategy>(
      std::move(std::get<std::unique_ptr<pluginhost::StrategyInstance>>(made))));
}

}  // namespace ebike::assistd
