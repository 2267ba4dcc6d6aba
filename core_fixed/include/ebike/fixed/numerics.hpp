// The Q formats of each quantity in the fixed-point core.
//
// Conventions: see ebike/fixed/q.hpp for the arithmetic. Ranges chosen from the physics:
// - Torque Q8_23: ±256 N·m, LSB 1.19e-7 N·m (pedal torque ≤ 150 N·m standing, motor ≤ 80).
// - AngularSpeed Q8_23: ±256 rad/s (cadence ≤ 20 rad/s, hub motor ≤ 60 rad/s).
// - Speed Q8_23: ±256 m/s.
// - Angle: BinaryAngle, one turn = 2^32.
// - Duration Q0_31: [0, 1) s, LSB 4.66e-10 s (1 kHz tick = 2147484 LSB, rel. error 2.3e-7).
// - Ratio Q8_23: ±256.
// - Power Q16_15: ±65536 W, LSB 3.05e-5 W.
// - Gradient Q2_29: ±4 rad.
// - Length Q16_15: ±65536 m, LSB 3.05e-5 m.
#pragma once

#include "ebike/fixed/angle.hpp"
#include "ebike/fixed/q.hpp"
#include "ebike/law/interface.hpp"

namespace ebike::fixed {

struct Numerics {
  using Torque = Q8_23;
  using AngularSpeed = Q8_23;
  using Speed = Q8_23;
  using Angle = BinaryAngle;
  using Duration = Q0_31;
  using Ratio = Q8_23;
  using Power = Q16_15;
  using Gradient = Q2_29;
  using Length = Q16_15;
};
static_assert(law::Numerics<Numerics>);

}  // namespace ebike::fixed
