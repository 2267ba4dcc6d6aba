// The "noassist" strategy: always zero torque, float and fixed, no parameters. The daemon's
// fallback when a strategy faults or none is configured: it cannot fail, so a fallback to it
// always succeeds (the limiter's cut-off ramp still shapes the way down to zero).
#include <cstdint>
#include <memory>
#include <stdexcept>

#include "ebike/plugin/abi.h"
#include "ebike/plugin/cxx.hpp"

namespace {

class Zero final : public ebike::plugin::Instance {
 public:
  int reset_f64(const ebike_seed_f64& /*seed*/) noexcept override { return ebike::plugin::kOk; }
  int step_f64(const ebike_input_f64& /*in*/, ebike_output_f64& out) noexcept override {
    out.motor_torque_nm = 0.0;
    return ebike::plugin::kOk;
  }
  int reset_q(const ebike_seed_q& /*seed*/) noexcept override { return ebike::plugin::kOk; }
  int step_q(const ebike_input_q& /*in*/, ebike_output_q& out) noexcept override {
    out.motor_torque_nm_q8_23 = 0;
    return ebike::plugin::kOk;
  }
};

std::unique_ptr<ebike::plugin::Instance> make(std::uint32_t numeric, const double* /*values*/,
                                              std::uint32_t count) {
  if (count != 0) throw std::invalid_argument("noassist takes no parameters");
  if (numeric != EBIKE_NUMERIC_FLOAT && numeric != EBIKE_NUMERIC_FIXED)
    throw std::invalid_argument("unknown numeric");
  return std::make_unique<Zero>();
}

constexpr ebike_plugin_descriptor kDescriptor = ebike::plugin::make_descriptor<&make>(
    "noassist", EBIKE_BUILTIN_VERSION, "always zero torque: the daemon's fallback strategy",
    EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED);

}  // namespace

extern "C" const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
