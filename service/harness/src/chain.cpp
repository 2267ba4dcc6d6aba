#include "ebike/harness/chain.hpp"

#include <type_traits>
#include <utility>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/host/limiter_convert.hpp"
#include "ebike/fixed/laws/all.hpp"
#include "ebike/fixed/safety_limiter.hpp"
#include "ebike/float/laws/all.hpp"
#include "ebike/float/laws/defaults.hpp"
#include "ebike/float/safety_limiter.hpp"

namespace ebike::harness {
namespace {

ChainOutput bypass(double law_torque_nm) {
  return {law_torque_nm, law_torque_nm, law::SafetyFault::kNone, law::LimiterState::kAssist};
}

template <class Law>
class FloatChain final : public Chain {
 public:
  explicit FloatChain(const ChainConfig& config)
      : law_(config.law_params),
        limiter_(config.limiter_params),
        apply_limiter_(config.apply_limiter) {}

  ChainOutput step(const law::AssistInput<flt::Numerics>& in) override {
    const law::AssistCommand<flt::Numerics> requested = law_.step(in);
    if (!apply_limiter_) return bypass(requested.motor_torque_nm);
    const auto limited = limiter_.step(in, requested);
    return {requested.motor_torque_nm, limited.motor_torque_nm, limited.faults, limited.state};
  }
  void rider_reset() override { limiter_.rider_reset(); }
  [[nodiscard]] std::string_view law_name() const override { return Law::name; }
  [[nodiscard]] NumericKind numeric() const override { return NumericKind::Float; }

 private:
  Law law_;
  flt::SafetyLimiter limiter_;
  bool apply_limiter_;
};

template <class Law>
class FixedChain final : public Chain {
 public:
  explicit FixedChain(const ChainConfig& config)
      : law_(fixed::host::to_fixed(config.law_params)),
        limiter_(fixed::host::to_fixed(config.limiter_params)),
        apply_limiter_(config.apply_limiter) {}

  ChainOutput step(const law::AssistInput<flt::Numerics>& in) override {
    const law::AssistInput<fixed::Numerics> q_in = fixed::host::to_fixed(in);
    const law::AssistCommand<fixed::Numerics> requested = law_.step(q_in);
    if (!apply_limiter_) return bypass(fixed::host::to_double(requested).motor_torque_nm);
    const auto limited = fixed::host::to_float(limiter_.step(q_in, requested));
    return {fixed::host::to_double(requested).motor_torque_nm, limited.motor_torque_nm,
            limited.faults, limited.state};
  }
  void rider_reset() override { limiter_.rider_reset(); }
  [[nodiscard]] std::string_view law_name() const override { return Law::name; }
  [[nodiscard]] NumericKind numeric() const override { return NumericKind::Fixed; }

 private:
  Law law_;
  fixed::SafetyLimiter limiter_;
  bool apply_limiter_;
};

}  // namespace

std::string_view to_string(NumericKind kind) noexcept {
  return kind == NumericKind::Float ? "float" : "fixed";
}

ChainConfig default_chain_config() {
  return ChainConfig{flt::default_assist_params(), law::LimiterParams<flt::Numerics>{}};
}

ChainConfig quantised(const ChainConfig& config) {
  ChainConfig q = config;
  q.law_params = fixed::host::to_double(fixed::host::to_fixed(config.law_params));
  q.limiter_params = fixed::host::to_double(fixed::host::to_fixed(config.limiter_params));
  return q;
}

std::vector<std::string_view> law_names() {
  const auto& names = flt::AllLaws::names;
  return {names.begin(), names.end()};
}

std::unique_ptr<Chain> make_chain(std::string_view law, NumericKind numeric,
                                  const ChainConfig& config) {
  std::unique_ptr<Chain> chain;
  fixed::host::for_each_law_pair([&](auto pair) {
    using Pair = decltype(pair);
    if (chain || Pair::name != law) return;
    if (numeric == NumericKind::Float) {
      chain = std::make_unique<FloatChain<typename Pair::float_law>>(config);
    } else {
      chain = std::make_unique<FixedChain<typename Pair::fixed_law>>(config);
    }
  });
  return chain;
}

}  // namespace ebike::harness
