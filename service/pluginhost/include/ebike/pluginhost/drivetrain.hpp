// The drivetrain kinds a plugin, a strategy and a backend drive: the one Drivetrain enum of the
// host side (ebike::assistd::Drivetrain is an alias of it). A header of its own, with no
// dependency, because the daemon's backend.hpp includes it and is also compiled by libraries
// that see neither the fixed core nor the plugin SDK (the motor-controller link).
//
// Conventions
// - Values as the plugin ABI's EBIKE_DRIVETRAIN_* (plugins/sdk/include/ebike/plugin/abi.h;
//   static_assert in cvt_io.hpp, which includes the ABI).
// - kTorque: a hub or mid motor commanded in N·m (ebike::law). kCvt: the power-split CVT of
//   seed 002, MG1 speed-controlled + MG2 torque-controlled (ebike/cvt/signals.hpp).
#pragma once

#include <cstdint>

namespace ebike::pluginhost {

enum class Drivetrain : std::uint32_t { kTorque = 0, kCvt = 1 };

}  // namespace ebike::pluginhost
