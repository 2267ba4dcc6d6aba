// What a CVT-drivetrain strategy sees and returns on the host side (plugin ABI 1.1,
// plugins/sdk/include/ebike/plugin/abi.h): the estimator's Estimate of the power-split CVT of
// seed 002 plus the rider's controls in, the MG1 target speed and MG2 target torque out.
//
// Conventions
// - Signs and units as ebike/cvt/signals.hpp (positive = forward; SI doubles in float).
// - Fixed: CvtInputFixed / CvtSeedFixed live in the float-free half, cvt_io_q.hpp (Q formats
//   of ebike/fixed/cvt/signals.hpp), which the plugins' fixed paths include alone.
// - Rate: one step per control tick (1 kHz).
#pragma once

#include <cstdint>

#include "ebike/cvt/signals.hpp"
#include "ebike/plugin/abi.h"
#include "ebike/pluginhost/cvt_io_q.hpp"
#include "ebike/pluginhost/drivetrain.hpp"

namespace ebike::pluginhost {

// Which drivetrain a plugin drives: Drivetrain (drivetrain.hpp) carries the ABI's values.
static_assert(static_cast<std::uint32_t>(Drivetrain::kTorque) == EBIKE_DRIVETRAIN_TORQUE);
static_assert(static_cast<std::uint32_t>(Drivetrain::kCvt) == EBIKE_DRIVETRAIN_CVT);

struct CvtInputFloat {
  cvt::Estimate estimate{};  // crank_angle_rad: wrapped to [0, 2π) before it reaches a plugin
  double dt_s = 1.0e-3;
  std::uint8_t assist_level = 0;
  bool brake = false;
};

// Bumpless hand-over: the command that last reached the motors and the last input.
struct CvtSeedFloat {
  cvt::Command last_command{};
  CvtInputFloat last_input{};
};

}  // namespace ebike::pluginhost
