// Deliberately bad host half of a plugin: it defines its fixed instance's step_q itself (the
// fixed path back in a translation unit that also holds floating point), which the split check
// must reject.
#include "ebike/plugin/abi.h"
#include "ebike/plugin/cxx.hpp"

namespace ebike::builtin {

template <class Law>
class FixedInstance final : public plugin::Instance {
 public:
  int step_q(const ebike_input_q& /*in*/, ebike_output_q& out) noexcept override {
    out.motor_torque_nm_q8_23 = 0;
    return plugin::kOk;
  }
};

template class FixedInstance<int>;

double host_scale(double x) { return 2.0 * x; }

}  // namespace ebike::builtin
