// A C++ test plugin that breaks the ABI's rule on purpose: its step and reset callbacks let an
// exception escape into the host (which must turn it into a fault with a zero command).
// With THROWING_CVT it is the CVT-drivetrain twin "throwing_cvt" (ABI 1.1 callbacks).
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
[[maybe_unused]] int reset_f64(void* /*instance*/, const ebike_seed_f64* /*seed*/) {
  throw std::runtime_error("reset_f64");
}
[[maybe_unused]] int step_f64(void* /*instance*/, const ebike_input_f64* /*in*/,
                              ebike_output_f64* out) {
  out->motor_torque_nm = 42.0;  // written before the throw: the host must not pass it on
  throw std::runtime_error("step_f64");
}
[[maybe_unused]] int reset_q(void* /*instance*/, const ebike_seed_q* /*seed*/) {
  throw std::runtime_error("reset_q");
}
[[maybe_unused]] int step_q(void* /*instance*/, const ebike_input_q* /*in*/, ebike_output_q* out) {
  out->motor_torque_nm_q8_23 = 42 << 23;
  throw std::runtime_error("step_q");
}

[[maybe_unused]] int reset_cvt_f64(void* /*instance*/, const ebike_cvt_seed_f64* /*seed*/) {
  throw std::runtime_error("reset_cvt_f64");
}
[[maybe_unused]] int step_cvt_f64(void* /*instance*/, const ebike_cvt_input_f64* /*in*/,
                                  ebike_cvt_output_f64* out) {
  out->mg1_speed_target_rad_s = 42.0;  // written before the throw: the host must not pass it on
  out->mg2_torque_target_nm = 42.0;
  throw std::runtime_error("step_cvt_f64");
}
[[maybe_unused]] int reset_cvt_q(void* /*instance*/, const ebike_cvt_seed_q* /*seed*/) {
  throw std::runtime_error("reset_cvt_q");
}
[[maybe_unused]] int step_cvt_q(void* /*instance*/, const ebike_cvt_input_q* /*in*/,
                                ebike_cvt_output_q* out) {
  out->mg1_speed_target_rad_s_q12_19 = 42 << 19;
  out->mg2_torque_target_nm_q8_23 = 42 << 23;
  throw std::runtime_error("step_cvt_q");
}

#if defined(THROWING_CVT)
const ebike_plugin_descriptor kDescriptor{
    static_cast<std::uint32_t>(sizeof(ebike_plugin_descriptor)),
    EBIKE_PLUGIN_ABI_MAJOR,
    EBIKE_PLUGIN_ABI_MINOR,
    "throwing_cvt",
    "0.0.1",
    "a CVT plugin that throws from every real-time callback",
    EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED,
    0,
    nullptr,
    create,
    destroy,
    nullptr,
    nullptr,
    nullptr,
    nullptr,
    EBIKE_DRIVETRAIN_CVT,
    reset_cvt_f64,
    step_cvt_f64,
    reset_cvt_q,
    step_cvt_q,
};
#else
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
#endif

}  // namespace

extern "C" const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
