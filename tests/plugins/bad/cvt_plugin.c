/* CVT-drivetrain test plugins (ABI 1.1), one module per CVT_* define
 * (tests/plugins/plugins_tests.cmake). The base is a valid plugin "cvt_echo": MG1 target =
 * gain x MG1 speed estimate, MG2 target = gain x cyclist torque, float and fixed, one parameter
 * "gain". Each define breaks exactly one thing, so each refusal message can be checked alone. */
#include <ebike/plugin/abi.h>

#include <stdint.h>
#include <stdlib.h>

#ifndef CVT_NAME
#define CVT_NAME "cvt_echo"
#endif

static const ebike_param_desc kParams[] = {
    {"gain", "target per estimate", 0.0, 1.0, 0.5},
};

typedef struct instance {
  double gain;
  int32_t gain_q1_30;
} instance;

static void* create(uint32_t numeric, const double* values, uint32_t count, char* error,
                    size_t error_size) {
  instance* self;
  (void)numeric;
  (void)count;
  (void)error;
  (void)error_size;
  self = (instance*)malloc(sizeof *self);
  if (self == NULL) return NULL;
  self->gain = values[0];
  self->gain_q1_30 = (int32_t)(values[0] * 1073741824.0 + 0.5);
  return self;
}

static void destroy(void* p) { free(p); }

static int reset_cvt_f64(void* p, const ebike_cvt_seed_f64* seed) {
  (void)p;
  (void)seed;
  return 0;
}

static int step_cvt_f64(void* p, const ebike_cvt_input_f64* in, ebike_cvt_output_f64* out) {
  const instance* self = (const instance*)p;
  out->mg1_speed_target_rad_s = self->gain * in->mg1_speed_rad_s;
  out->mg2_torque_target_nm = self->gain * in->cyclist_torque_nm;
  return 0;
}

static int reset_cvt_q(void* p, const ebike_cvt_seed_q* seed) {
  (void)p;
  (void)seed;
  return 0;
}

#if defined(CVT_NO_STEP_Q)
__attribute__((unused)) /* defined but left out of the descriptor */
#endif
static int
step_cvt_q(void* p, const ebike_cvt_input_q* in, ebike_cvt_output_q* out) {
  const instance* self = (const instance*)p;
  const int64_t half = INT64_C(1) << 29;
  out->mg1_speed_target_rad_s_q12_19 =
      (int32_t)(((int64_t)self->gain_q1_30 * in->mg1_speed_rad_s_q12_19 + half) >> 30);
  out->mg2_torque_target_nm_q8_23 =
      (int32_t)(((int64_t)self->gain_q1_30 * in->cyclist_torque_nm_q8_23 + half) >> 30);
#if defined(CVT_INCONSISTENT)
  out->mg2_torque_target_nm_q8_23 += 1 << 23; /* +1 N·m: not what the float twin computes */
#endif
  return 0;
}

#if defined(CVT_WITH_TORQUE)
/* A torque callback on a CVT plugin: the host must refuse it. */
static int step_f64(void* p, const ebike_input_f64* in, ebike_output_f64* out) {
  (void)p;
  (void)in;
  out->motor_torque_nm = 0.0;
  return 0;
}
#define DESC_STEP_F64 step_f64
#else
#define DESC_STEP_F64 NULL
#endif

#if defined(CVT_NO_STEP_Q)
#define DESC_STEP_CVT_Q NULL
#else
#define DESC_STEP_CVT_Q step_cvt_q
#endif

static const ebike_plugin_descriptor kDescriptor = {
    (uint32_t)sizeof(ebike_plugin_descriptor),
    EBIKE_PLUGIN_ABI_MAJOR,
    EBIKE_PLUGIN_ABI_MINOR,
    CVT_NAME,
    "0.0.1",
    "a CVT test plugin",
    EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED,
    (uint32_t)(sizeof kParams / sizeof kParams[0]),
    kParams,
    create,
    destroy,
    NULL,
    DESC_STEP_F64,
    NULL,
    NULL,
    EBIKE_DRIVETRAIN_CVT,
    reset_cvt_f64,
    step_cvt_f64,
    reset_cvt_q,
    DESC_STEP_CVT_Q,
};

const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
