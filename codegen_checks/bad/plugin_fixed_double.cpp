// Deliberately bad plugin fixed path: a step_q that scales the pedal torque through a double,
// which the plugin fixed-path check (-mgeneral-regs-only) must refuse. Clean otherwise: it
// compiles without warnings on the host, so the only reason to fail is the floating point.
#include <cstdint>

#include "ebike/plugin/abi.h"
#include "ebike/plugin/cxx.hpp"

namespace ebike::builtin {

class BadFixedInstance final : public plugin::Instance {
 public:
  int step_q(const ebike_input_q& in, ebike_output_q& out) noexcept override;
};

int BadFixedInstance::step_q(const ebike_input_q& in, ebike_output_q& out) noexcept {
  const double torque_nm = static_cast<double>(in.pedal_torque_nm_q8_23) / 8388608.0;
  out.motor_torque_nm_q8_23 = static_cast<std::int32_t>(0.5 * torque_nm * 8388608.0);
  return plugin::kOk;
}

}  // namespace ebike::builtin
