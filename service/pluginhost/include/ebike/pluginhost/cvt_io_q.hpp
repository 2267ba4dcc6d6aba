// The fixed-point half of what a CVT-drivetrain strategy sees and returns on the host side
// (plugin ABI 1.1): the fixed estimator's Estimate plus the rider's controls in, the fixed MG1
// target speed and MG2 target torque out. Float-free, so that the built-in plugins' fixed
// paths (plugins/builtin/fixed/, cross-built with -mgeneral-regs-only, docs/codegen.md) use
// the very structs the host uses; the float half and the drivetrain checks are cvt_io.hpp.
//
// Conventions
// - Q formats of ebike/fixed/cvt/signals.hpp: torques Q8_23, MG1 speed Q12_19, dt Q0_31, crank
//   angle a binary angle wrapped to one turn. Signs as ebike/cvt/signals.hpp (positive =
//   forward).
// - No floating point here or in what this includes (the fixed core only).
// - Rate: one step per control tick (1 kHz).
#pragma once

#include <cstdint>

#include "ebike/fixed/cvt/signals.hpp"

namespace ebike::pluginhost {

struct CvtInputFixed {
  fixed::cvt::Estimate estimate{};
  fixed::cvt::Duration dt_s = fixed::cvt::Duration::from_raw(2147484);  // 1 ms
  std::uint8_t assist_level = 0;
  bool brake = false;
};

// Bumpless hand-over: the command that last reached the motors and the last input.
struct CvtSeedFixed {
  fixed::cvt::Command last_command{};
  CvtInputFixed last_input{};
};

}  // namespace ebike::pluginhost
