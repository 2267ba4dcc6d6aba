// One control tick as a bare-metal firmware runs it, built only by codegen_checks/mcu_build.sh
// (never part of a product target): the stack check's entry for "one tick". It wires the
// fixed core's control-path entries in the daemon's order (service/assistd ControlLoop::tick):
// input conditioning -> the active law (any of fixed::AllLaws, chosen at run time) -> the
// assist scale -> the safety limiter. The call graph GCC writes for this file makes the tick's
// worst case one number: this frame plus the deepest of the three calls.
//
// Conventions: fixed::Numerics (Q formats of ebike/fixed/numerics.hpp), one call per tick at
// the rate of RawSensorInput::dt_us; no heap, no floating point, no exceptions.
#include <cstddef>
#include <tuple>
#include <utility>

#include "ebike/fixed/conditioning/stage.hpp"
#include "ebike/fixed/laws/all.hpp"
#include "ebike/fixed/safety_limiter.hpp"

namespace ebike::codegen {

namespace detail {

template <class List>
struct LawPointers;
template <class... Laws>
struct LawPointers<law::LawList<Laws...>> {
  using type = std::tuple<Laws*...>;
};

}  // namespace detail

// What the firmware owns: every law (constructed at start-up, not here), the stage, the
// limiter and the index of the active law.
struct Controller {
  fixed::ConditioningStage* conditioning;
  typename detail::LawPointers<fixed::AllLaws>::type laws;
  fixed::SafetyLimiter* limiter;
  std::size_t active;
};

namespace detail {

template <std::size_t... I>
law::AssistCommand<fixed::Numerics> step_active(const Controller& c,
                                                const law::AssistInput<fixed::Numerics>& in,
                                                std::index_sequence<I...>) noexcept {
  law::AssistCommand<fixed::Numerics> cmd{};
  static_cast<void>(((c.active == I ? (cmd = std::get<I>(c.laws)->step(in), true) : false) || ...));
  return cmd;
}

}  // namespace detail

law::LimitedCommand<fixed::Numerics> tick(Controller& c, const law::RawSensorInput& raw) noexcept;

law::LimitedCommand<fixed::Numerics> tick(Controller& c, const law::RawSensorInput& raw) noexcept {
  const law::ConditionedInput<fixed::Numerics> conditioned = c.conditioning->step(raw);
  law::AssistCommand<fixed::Numerics> cmd =
      detail::step_active(c, conditioned.input, std::make_index_sequence<fixed::AllLaws::size>{});
  cmd.motor_torque_nm =
      fixed::mul<fixed::Numerics::Torque>(cmd.motor_torque_nm, conditioned.assist_scale);
  return c.limiter->step(conditioned.input, cmd);
}

}  // namespace ebike::codegen
