/* Deliberately bad (and one deliberately good) test plugins, one module per BAD_* define
 * (tests/plugins/plugins_tests.cmake). The base is a valid plugin "ratio_half": motor torque =
 * 0.5 x pedal torque for forward pedal torque, float and fixed, one parameter "gain".
 * Each define breaks exactly one thing, so each refusal message can be checked alone. */
#include <ebike/plugin/abi.h>

#include <stdint.h>
#include <stdlib.h>

#ifndef BAD_NAME
#define BAD_NAME "ratio_half"
#endif

#ifndef BAD_PARAM_NAME
#define BAD_PARAM_NAME "gain"
#endif

static const ebike_param_desc kParams[] = {
#if defined(BAD_RANGE)
    {"gain", "min above max", 5.0, 1.0, 2.0},
#elif defined(BAD_DEFAULT)
    {"gain", "default outside", 0.0, 1.0, 2.0},
#elif defined(BAD_DUP_PARAM)
    {"gain", "first", 0.0, 1.0, 0.5},
    {"gain", "second", 0.0, 1.0, 0.5},
#else
    {BAD_PARAM_NAME, "motor torque per pedal torque", 0.0, 1.0, 0.5},
#endif
};

typedef struct instance {
  double gain;
  int32_t gain_q8_23;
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
  self->gain_q8_23 = (int32_t)(values[0] * 8388608.0 + 0.5);
  return self;
}

static void destroy(void* p) { free(p); }

static int reset_f64(void* p, const ebike_seed_f64* seed) {
  (void)p;
  (void)seed;
  return 0;
}

static int step_f64(void* p, const ebike_input_f64* in, ebike_output_f64* out) {
  const instance* self = (const instance*)p;
  out->motor_torque_nm = in->pedal_torque_nm > 0.0 ? self->gain * in->pedal_torque_nm : 0.0;
#if defined(BAD_NEGATIVE_OFFSET)
  out->motor_torque_nm = -0x1p-10; /* both numerics 2^-10 N.m below zero, every tick */
#endif
#if defined(BAD_FAILS)
  return 7;
#else
  return 0;
#endif
}

static int reset_q(void* p, const ebike_seed_q* seed) {
  (void)p;
  (void)seed;
  return 0;
}

#if defined(BAD_NO_STEP_Q)
__attribute__((unused)) /* defined but left out of the descriptor */
#endif
static int
step_q(void* p, const ebike_input_q* in, ebike_output_q* out) {
  const instance* self = (const instance*)p;
  int64_t q = 0;
  if (in->pedal_torque_nm_q8_23 > 0) {
    q = ((int64_t)self->gain_q8_23 * in->pedal_torque_nm_q8_23 + (INT64_C(1) << 22)) >> 23;
  }
#if defined(BAD_INCONSISTENT)
  q += INT64_C(1) << 23; /* +1 N·m: the fixed twin does not compute what the float one does */
#endif
#if defined(BAD_FIXED_OFFSET_Q)
  q += (int64_t)BAD_FIXED_OFFSET_Q; /* a small float/fixed disagreement, in Q8_23 LSBs */
#endif
#if defined(BAD_NEGATIVE_OFFSET)
  q = -(INT64_C(1) << 13); /* -2^-10 N.m, as the float path */
#endif
  out->motor_torque_nm_q8_23 = (int32_t)q;
#if defined(BAD_FAILS)
  return 7;
#else
  return 0;
#endif
}

#if defined(BAD_ABI_MAJOR2)
#define DESC_MAJOR 2
#else
#define DESC_MAJOR EBIKE_PLUGIN_ABI_MAJOR
#endif

#if defined(BAD_OVERSIZED)
#define DESC_SIZE 8192u
#elif defined(BAD_UNDERSIZED)
#define DESC_SIZE 40u
#elif defined(BAD_V10_SIZE)
/* An ABI 1.0 plugin: the host must not read past step_q (the 1.1 fields below hold garbage). */
#define DESC_SIZE ((uint32_t)EBIKE_PLUGIN_DESCRIPTOR_SIZE_1_0)
#elif defined(BAD_BETWEEN_SIZES)
/* Part of the 1.1 fields: the drivetrain and half of a function pointer. */
#define DESC_SIZE ((uint32_t)(EBIKE_PLUGIN_DESCRIPTOR_SIZE_1_0 + 4u))
#else
#define DESC_SIZE ((uint32_t)sizeof(ebike_plugin_descriptor))
#endif

#if defined(BAD_NO_NUMERICS)
#define DESC_NUMERICS 0u
#else
#define DESC_NUMERICS (EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED)
#endif

#if defined(BAD_TOO_MANY_PARAMS)
#define DESC_PARAM_COUNT (EBIKE_PLUGIN_MAX_PARAMS + 1u)
#else
#define DESC_PARAM_COUNT ((uint32_t)(sizeof kParams / sizeof kParams[0]))
#endif

#if defined(BAD_NO_STEP_Q)
#define DESC_STEP_Q NULL
#else
#define DESC_STEP_Q step_q
#endif

#if defined(BAD_V10_SIZE) || defined(BAD_DRIVETRAIN)
#define DESC_DRIVETRAIN 7u
#else
#define DESC_DRIVETRAIN EBIKE_DRIVETRAIN_TORQUE
#endif

#if defined(BAD_V10_SIZE) || defined(BAD_TORQUE_WITH_CVT)
/* A CVT callback that must never be called (a torque plugin, or beyond a 1.0 struct_size). */
static int step_cvt_q(void* p, const ebike_cvt_input_q* in, ebike_cvt_output_q* out) {
  (void)p;
  (void)in;
  out->mg1_speed_target_rad_s_q12_19 = 1;
  out->mg2_torque_target_nm_q8_23 = 1;
  return 0;
}
#define DESC_STEP_CVT_Q step_cvt_q
#else
#define DESC_STEP_CVT_Q NULL
#endif

static const ebike_plugin_descriptor kDescriptor = {
    DESC_SIZE,
    DESC_MAJOR,
    EBIKE_PLUGIN_ABI_MINOR,
    BAD_NAME,
    "0.0.1",
    "a test plugin",
    DESC_NUMERICS,
    DESC_PARAM_COUNT,
    kParams,
    create,
    destroy,
    reset_f64,
    step_f64,
    reset_q,
    DESC_STEP_Q,
    DESC_DRIVETRAIN,
    NULL,
    NULL,
    NULL,
    DESC_STEP_CVT_Q,
};

#if defined(BAD_MISSING_SYMBOL)
/* Exported under another name: the host finds no ebike_plugin_entry. */
EBIKE_PLUGIN_EXPORT const ebike_plugin_descriptor* ebike_plugin_entry_v0(void);
const ebike_plugin_descriptor* ebike_plugin_entry_v0(void) { return &kDescriptor; }
#else
const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
#endif
