// A C++ test plugin that breaks the ABI's rule on purpose: its step and reset callbacks let an
// exception escape into the host (which must turn it into a fault with a zero command).
#include <cstdint>
#include <cstdlib>
#include <stdexcept>

#include "ebike/plugin/abi.h"

namespace {

int g_instance = 0;

void* create(std::uint32_t /*numeric*/, const double* /*values*/, std::uint32_t /*count*/,
             char* /*error*/, std::size_t /*error_size*/) {
  return &g_instance;
}
void destroy(void* /*instance*/) {}
int reset_f64(void* /*instance*/, const ebike_seed_f64* /*seed*/) {
  throw std::runtime_error("reset_f64");
}
int step_f64(void* /*instance*/, const ebike_input_f64* /*in*/, ebike_output_f64* out) {
  out->motor_torque_nm = 42.0;  // written before the throw: the host must not pass it on
  throw std::runtime_error("step_f64");
}
int reset_q(void* /*instance*/, const ebike_seed_q* /*seed*/) {
  throw std::runtime_error("reset_q");
}
int step_q(void* /*instance*/, const ebike_input_q* /*in*/, ebike_output_q* out) {
  out->motor_torque_nm_q8_23 = 42 << 23;
  throw std::runtime_error("step_q");
}

const ebike_plugin_descriptor kDescriptor{
    static_cast<std::uint32_t>(sizeof(ebike_plugin_descriptor)),
    EBIKE_PLUGIN_ABI_MAJOR,
    EBIKE_PLUGIN_ABI_MINOR,
    "throwing",
    "0.0.1",
    "throws from every real-time callback",
    EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED,
    0,
    nullptr,
    create,
    destroy,
    reset_f64,
    step_f64,
    reset_q,
    step_q,
    EBIKE_DRIVETRAIN_TORQUE,
    nullptr,
    nullptr,
    nullptr,
    nullptr,
};

}  // namespace

extern "C" const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
