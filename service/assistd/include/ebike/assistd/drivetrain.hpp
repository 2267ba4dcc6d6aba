// The drivetrain kinds a backend and a strategy drive: the plugin host's one Drivetrain enum
// (ebike/pluginhost/drivetrain.hpp), named in the daemon's namespace, and its text. The
// pluginhost header has no dependency, so the libraries that compile backend.hpp against the
// float core alone (the motor-controller link) see it too.
//
// Conventions
// - Values as the plugin ABI's EBIKE_DRIVETRAIN_* (static_assert in cvt_io.hpp).
// - kTorque: a hub or mid motor commanded in N·m (ebike::law). kCvt: the power-split CVT of
//   seed 002, MG1 speed-controlled + MG2 torque-controlled (ebike/cvt/signals.hpp).
#pragma once

#include <string_view>

#include "ebike/pluginhost/drivetrain.hpp"

namespace ebike::assistd {

using Drivetrain = pluginhost::Drivetrain;

// "torque", "cvt".
[[nodiscard]] std::string_view to_string(Drivetrain drivetrain) noexcept;

}  // namespace ebike::assistd
