// The floating-point reference numerics: every quantity is a double in SI units
// (angles in radians, crank angle wrapped to [0, 2π)).
#pragma once

#include "ebike/law/interface.hpp"

namespace ebike::flt {

struct Numerics {
  using Torque = double;
  using AngularSpeed = double;
  using Speed = double;
  using Angle = double;
  using Duration = double;
  using Ratio = double;
  using Power = double;
  using Gradient = double;
  using Length = double;
};
static_assert(law::Numerics<Numerics>);

}  // namespace ebike::flt
