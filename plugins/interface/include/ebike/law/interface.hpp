// The assist-law interface shared by the float core, the Q-format core and the plugins.
//
// Conventions
// - Everything is templated on a Numerics policy N that names one type per quantity
//   (ebike::flt::Numerics: double everywhere; ebike::fixed::Numerics: Q formats and a binary
//   angle). A law is written once per core against these names; the equivalence harness runs
//   the two on the same inputs.
// - Signs: positive torque drives the bike forward; cadence is positive when pedalling
//   forward; crank angle 0 = right crank at top dead centre, increasing forward.
// - Torques: pedal_torque_nm is the rider's torque at the crank axle (both legs);
//   motor_torque_nm is the motor's torque at its output (the wheel, for a hub motor).
// - Rate: one step per control tick; dt_s is the tick (1 ms at 1 kHz by default).
// - A law never sees the motor directly: every command passes the safety limiter.
#pragma once

#include <concepts>
#include <cstdint>
#include <string_view>

namespace ebike::law {

// Assist levels 0 (off) .. kMaxAssistLevel, as on the handlebar remotes of the open firmwares.
inline constexpr std::uint8_t kMaxAssistLevel = 5;
inline constexpr std::size_t kAssistLevels = kMaxAssistLevel + 1;

// A numerics policy names the representation of each quantity.
template <class N>
concept Numerics = requires {
  typename N::Torque;        // N·m
  typename N::AngularSpeed;  // rad/s
  typename N::Speed;         // m/s
  typename N::Angle;         // crank angle (rad in float, binary angle in fixed)
  typename N::Duration;      // s
  typename N::Ratio;         // dimensionless gain
  typename N::Power;         // W
  typename N::Gradient;      // road gradient angle, rad
  typename N::Length;        // m
};

// What a law sees each tick.
template <Numerics N>
struct AssistInput {
  typename N::Torque pedal_torque_nm{};
  typename N::Angle crank_angle{};
  typename N::AngularSpeed cadence_rad_s{};
  typename N::Speed wheel_speed_mps{};
  typename N::Duration dt_s{};
  std::uint8_t assist_level = 0;
  bool brake = false;
  bool walk = false;
  // Optional estimator outputs; valid only when estimate_valid is set.
  bool estimate_valid = false;
  typename N::Torque est_rider_torque_nm{};
  typename N::Gradient est_gradient_rad{};
};

// What a law returns each tick: the torque it asks the motor for, before the limiter.
template <Numerics N>
struct AssistCommand {
  typename N::Torque motor_torque_nm{};
};

// Bumpless hand-over: a law taking over from another starts from the last command that
// reached the motor and the last input, so its first output is continuous with it.
template <Numerics N>
struct AssistSeed {
  AssistCommand<N> last_command{};
  AssistInput<N> last_input{};
};

// A law: constructed from its core's parameter struct, stepped once per tick, re-seeded on
// hand-over. step() and reset() never allocate, block or throw.
template <class L>
concept AssistLaw = Numerics<typename L::numerics> &&
    requires(L law, const AssistInput<typename L::numerics>& in,
             const AssistSeed<typename L::numerics>& seed) {
  { law.step(in) }
  noexcept->std::same_as<AssistCommand<typename L::numerics>>;
  { law.reset(seed) }
  noexcept;
  { L::name } -> std::convertible_to<std::string_view>;
};

}  // namespace ebike::law
