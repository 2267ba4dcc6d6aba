// The drivetrain kinds a backend and a strategy drive. A header of its own, with no
// dependency, because backend.hpp is also compiled by libraries that see only the float core
// (the motor-controller link).
//
// Conventions
// - Values as the plugin ABI's EBIKE_DRIVETRAIN_* (static_assert in plugin_strategy.cpp).
// - kTorque: a hub or mid motor commanded in N·m (ebike::law). kCvt: the power-split CVT of
//   seed 002, MG1 speed-controlled + MG2 torque-controlled (ebike/cvt/signals.hpp).
#pragma once

#include <cstdint>
#include <string_view>

namespace ebike::assistd {

enum class Drivetrain : std::uint32_t { kTorque = 0, kCvt = 1 };

// "torque", "cvt".
[[nodiscard]] std::string_view to_string(Drivetrain drivetrain) noexcept;

}  // namespace ebike::assistd
