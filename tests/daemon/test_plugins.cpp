// Test strategy plugins for tests/daemon, written against the raw C ABI (abi.h) so that they
// can misbehave in ways the C++ helper would not let them:
// - test_slow (EBIKE_TEST_PLUGIN_SLOW): create() sleeps create_delay_s (default 2 s), then
//   behaves like a proportional law (gain × pedal torque).
// - test_misbehave (EBIKE_TEST_PLUGIN_MISBEHAVE): after `after_steps` good steps, step() does
//   what `mode` says: 1 NaN, 2 throw, 3 out-of-range torque, 4 non-zero return, 5 busy-wait
//   busy_us, 6 infinity. Mode 0 never misbehaves.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <new>
#include <stdexcept>
#include <thread>

#include "ebike/plugin/abi.h"

namespace {

struct Instance {
  std::uint32_t numeric = 0;
  double gain = 0.5;
  int mode = 0;
  double after_steps = 0.0;
  double busy_us = 0.0;
  std::uint64_t steps = 0;
};

#if defined(EBIKE_TEST_PLUGIN_SLOW)
constexpr const char* kName = "test_slow";
const ebike_param_desc kParams[] = {
    {"create_delay_s", "how long create() sleeps", 0.0, 10.0, 2.0},
    {"gain", "motor torque per N·m of pedal torque", 0.0, 2.0, 0.5},
};
#else
constexpr const char* kName = "test_misbehave";
const ebike_param_desc kParams[] = {
    {"mode", "0 good, 1 NaN, 2 throw, 3 out of range, 4 non-zero return, 5 busy-wait, 6 inf", 0.0,
     6.0, 0.0},
    {"after_steps", "good steps before misbehaving", 0.0, 1e9, 0.0},
    {"busy_us", "busy-wait per step in mode 5, µs", 0.0, 1e6, 0.0},
    {"gain", "motor torque per N·m of pedal torque", 0.0, 2.0, 0.5},
};
#endif
constexpr std::uint32_t kParamCount = sizeof kParams / sizeof kParams[0];

void* create(std::uint32_t numeric, const double* values, std::uint32_t count, char* error,
             size_t error_size) {
  if (count != kParamCount) {
    if (error_size > 0) error[0] = '\0';
    return nullptr;
  }
  auto* inst = new (std::nothrow) Instance;
  if (inst == nullptr) return nullptr;
  inst->numeric = numeric;
#if defined(EBIKE_TEST_PLUGIN_SLOW)
  std::this_thread::sleep_for(std::chrono::duration<double>(values[0]));
  inst->gain = values[1];
#else
  inst->mode = static_cast<int>(values[0]);
  inst->after_steps = values[1];
  inst->busy_us = values[2];
  inst->gain = values[3];
#endif
  return inst;
}

void destroy(void* p) { delete static_cast<Instance*>(p); }

// Returns true when this step misbehaves (and sets *value / *rc, or throws).
bool misbehave(Instance& inst, double& torque_nm, int& rc) {
  if (inst.mode == 0 || static_cast<double>(inst.steps) < inst.after_steps) return false;
  switch (inst.mode) {
    case 1:
      torque_nm = std::numeric_limits<double>::quiet_NaN();
      return true;
    case 2:
      throw std::runtime_error("test_misbehave: thrown from step");
    case 3:
      torque_nm = 1e6;
      return true;
    case 4:
      rc = 7;
      return true;
    case 5: {
      const auto until = std::chrono::steady_clock::now() +
                         std::chrono::duration<double, std::micro>(inst.busy_us);
      while (std::chrono::steady_clock::now() < until) {
      }
      return false;
    }
    case 6:
      torque_nm = std::numeric_limits<double>::infinity();
      return true;
    default:
      return false;
  }
}

int reset_f64(void*, const ebike_seed_f64*) { return 0; }
int reset_q(void*, const ebike_seed_q*) { return 0; }

int step_f64(void* p, const ebike_input_f64* in, ebike_output_f64* out) {
  auto& inst = *static_cast<Instance*>(p);
  double torque_nm = inst.gain * in->pedal_torque_nm;
  int rc = 0;
  misbehave(inst, torque_nm, rc);
  ++inst.steps;
  out->motor_torque_nm = torque_nm;
  return rc;
}

int step_q(void* p, const ebike_input_q* in, ebike_output_q* out) {
  auto& inst = *static_cast<Instance*>(p);
  double torque_nm = inst.gain * static_cast<double>(in->pedal_torque_nm_q8_23) / 8388608.0;
  int rc = 0;
  misbehave(inst, torque_nm, rc);
  ++inst.steps;
  // No NaN in Q formats: a non-finite or huge torque saturates (out of range for the limiter).
  const double raw = std::isfinite(torque_nm) ? torque_nm * 8388608.0 : 2147483647.0;
  out->motor_torque_nm_q8_23 = raw >= 2147483647.0 ? std::numeric_limits<std::int32_t>::max()
                                                   : static_cast<std::int32_t>(std::lround(raw));
  return rc;
}

const ebike_plugin_descriptor kDescriptor = {
    sizeof(ebike_plugin_descriptor),
    EBIKE_PLUGIN_ABI_MAJOR,
    EBIKE_PLUGIN_ABI_MINOR,
    kName,
    "1.0.0",
    "test plugin for tests/daemon",
    EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED,
    kParamCount,
    kParams,
    &create,
    &destroy,
    &reset_f64,
    &step_f64,
    &reset_q,
    &step_q,
    EBIKE_DRIVETRAIN_TORQUE,
    nullptr,
    nullptr,
    nullptr,
    nullptr,
};

}  // namespace

extern "C" EBIKE_PLUGIN_EXPORT const ebike_plugin_descriptor* ebike_plugin_entry(void) {
  return &kDescriptor;
}
