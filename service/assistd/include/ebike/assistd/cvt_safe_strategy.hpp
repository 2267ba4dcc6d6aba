// The CVT drivetrain's fallback strategy, "cvt_safe": what the loop runs after a CVT strategy
// faulted (the torque drivetrain's counterpart is the noassist plugin). It asks for nothing;
// while it is the active strategy the loop runs the CVT limiter in its safe mode
// (control_loop.hpp): MG2 0 and MG1 ramping to the "electronic freewheel" speed at which the
// crank stands still while the bike rolls on (ebike/cvt/limiter.hpp). It stays until an
// operator swaps in a new strategy (switch / set_param), as noassist does.
//
// Conventions
// - Built into the daemon (no plugin): it exists from start-up, so switching to it needs
//   nothing from the heap, and a CVT loop has a fallback whatever the plugin directory holds.
// - Control thread: step_cvt_* / reset_cvt_* return kOk with a zero command and never
//   allocate; the torque entry points are kFault (the loop never calls them on a CVT loop).
#pragma once

#include <string_view>

#include "ebike/assistd/strategy.hpp"

namespace ebike::assistd {

class CvtSafeStrategy final : public Strategy {
 public:
  static constexpr std::string_view kName = "cvt_safe";

  explicit CvtSafeStrategy(Numeric numeric) noexcept : numeric_(numeric) {}

  StrategyStatus step_float(const law::AssistInput<flt::Numerics>& /*in*/,
                            law::AssistCommand<flt::Numerics>& out) noexcept override {
    out = {};
    return StrategyStatus::kFault;
  }
  StrategyStatus step_fixed(const law::AssistInput<fixed::Numerics>& /*in*/,
                            law::AssistCommand<fixed::Numerics>& out) noexcept override {
    out = {};
    return StrategyStatus::kFault;
  }
  StrategyStatus reset_float(const law::AssistSeed<flt::Numerics>& /*seed*/) noexcept override {
    return StrategyStatus::kFault;
  }
  StrategyStatus reset_fixed(const law::AssistSeed<fixed::Numerics>& /*seed*/) noexcept override {
    return StrategyStatus::kFault;
  }
  StrategyStatus step_cvt_float(const pluginhost::CvtInputFloat& /*in*/,
                                cvt::Command& out) noexcept override {
    out = cvt::Command{};
    return StrategyStatus::kOk;
  }
  StrategyStatus step_cvt_fixed(const pluginhost::CvtInputFixed& /*in*/,
                                fixed::cvt::Command& out) noexcept override {
    out = fixed::cvt::Command{};
    return StrategyStatus::kOk;
  }
  StrategyStatus reset_cvt_float(const pluginhost::CvtSeedFloat& /*seed*/) noexcept override {
    return StrategyStatus::kOk;
  }
  StrategyStatus reset_cvt_fixed(const pluginhost::CvtSeedFixed& /*seed*/) noexcept override {
    return StrategyStatus::kOk;
  }

  [[nodiscard]] std::string_view name() const noexcept override { return kName; }
  [[nodiscard]] Numeric numeric() const noexcept override { return numeric_; }
  [[nodiscard]] Drivetrain drivetrain() const noexcept override { return Drivetrain::kCvt; }
  [[nodiscard]] const ParamValues& params() const noexcept override { return params_; }

 private:
  Numeric numeric_;
  ParamValues params_;
};

}  // namespace ebike::assistd
