/* gentle_ratio: an example strategy plugin in plain C99, built out of tree against the
 * installed SDK (see README in docs/plugins.md and this folder's CMakeLists.txt).
 *
 * The law: motor torque = ratio x pedal torque while the rider pedals forward (cadence above a
 * threshold, assist level 1..5, forward pedal torque), clamped to [0, max_torque_nm]; zero
 * otherwise. Stateless, so reset() has nothing to do.
 *
 * Conventions
 * - Both numerics. The float instance computes in doubles; the fixed instance converts its
 *   parameters to Q8_23 once in create() (management thread: doubles are allowed there) and
 *   then uses integers only: one product rounded to nearest, saturated to the Q8_23 span.
 * - step/reset never allocate, block or print; create() allocates the instance (malloc).
 */
#include <ebike/plugin/abi.h>

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define Q8_23_ONE 8388608.0 /* 2^23 */
#define Q8_23_MAX INT32_MAX

enum { kParamRatio = 0, kParamCadenceThreshold = 1, kParamMaxTorque = 2, kParamCount = 3 };

static const ebike_param_desc kParams[kParamCount] = {
    {"ratio", "motor torque per pedal torque", 0.0, 4.0, 0.8},
    {"cadence_threshold_rad_s", "assist only above this cadence (pedalling forward)", 0.0, 20.0,
     1.0},
    {"max_torque_nm", "upper bound of the motor torque", 0.0, 100.0, 30.0},
};

typedef struct gentle_ratio {
  uint32_t numeric;
  /* float numerics */
  double ratio;
  double cadence_threshold_rad_s;
  double max_torque_nm;
  /* fixed numerics: Q8_23 raw words */
  int32_t ratio_q8_23;
  int32_t cadence_threshold_rad_s_q8_23;
  int32_t max_torque_nm_q8_23;
} gentle_ratio;

/* Management thread only: a double in range to a Q8_23 word, rounded to nearest. */
static int32_t to_q8_23(double value) {
  const double scaled = value * Q8_23_ONE;
  if (scaled >= (double)Q8_23_MAX) return Q8_23_MAX;
  if (scaled <= -(double)Q8_23_MAX) return -Q8_23_MAX;
  return (int32_t)(scaled >= 0.0 ? scaled + 0.5 : scaled - 0.5);
}

static void* gr_create(uint32_t numeric, const double* values, uint32_t count, char* error,
                       size_t error_size) {
  gentle_ratio* self;
  if (count != kParamCount) {
    snprintf(error, error_size, "expected %u parameter values, got %u", (unsigned)kParamCount,
             (unsigned)count);
    return NULL;
  }
  if (numeric != EBIKE_NUMERIC_FLOAT && numeric != EBIKE_NUMERIC_FIXED) {
    snprintf(error, error_size, "unknown numeric %u", (unsigned)numeric);
    return NULL;
  }
  self = (gentle_ratio*)calloc(1, sizeof *self);
  if (self == NULL) {
    snprintf(error, error_size, "out of memory");
    return NULL;
  }
  self->numeric = numeric;
  self->ratio = values[kParamRatio];
  self->cadence_threshold_rad_s = values[kParamCadenceThreshold];
  self->max_torque_nm = values[kParamMaxTorque];
  self->ratio_q8_23 = to_q8_23(self->ratio);
  self->cadence_threshold_rad_s_q8_23 = to_q8_23(self->cadence_threshold_rad_s);
  self->max_torque_nm_q8_23 = to_q8_23(self->max_torque_nm);
  return self;
}

static void gr_destroy(void* instance) { free(instance); }

static int level_on(uint8_t level) { return level >= 1 && level <= 5; }

static int gr_reset_f64(void* instance, const ebike_seed_f64* seed) {
  (void)instance;
  (void)seed;
  return 0;
}

static int gr_step_f64(void* instance, const ebike_input_f64* in, ebike_output_f64* out) {
  const gentle_ratio* self = (const gentle_ratio*)instance;
  double torque_nm = 0.0;
  if (level_on(in->assist_level) && in->cadence_rad_s > self->cadence_threshold_rad_s &&
      in->pedal_torque_nm > 0.0) {
    torque_nm = self->ratio * in->pedal_torque_nm;
    if (torque_nm > self->max_torque_nm) torque_nm = self->max_torque_nm;
  }
  out->motor_torque_nm = torque_nm;
  return 0;
}

static int gr_reset_q(void* instance, const ebike_seed_q* seed) {
  (void)instance;
  (void)seed;
  return 0;
}

static int gr_step_q(void* instance, const ebike_input_q* in, ebike_output_q* out) {
  const gentle_ratio* self = (const gentle_ratio*)instance;
  int32_t torque = 0;
  if (level_on(in->assist_level) && in->cadence_rad_s_q8_23 > self->cadence_threshold_rad_s_q8_23 &&
      in->pedal_torque_nm_q8_23 > 0) {
    /* Q8_23 x Q8_23 = Q16_46 in 64 bits; back to Q8_23 rounding to nearest (both positive). */
    const int64_t product = (int64_t)self->ratio_q8_23 * (int64_t)in->pedal_torque_nm_q8_23;
    int64_t q = (product + (INT64_C(1) << 22)) >> 23;
    if (q > self->max_torque_nm_q8_23) q = self->max_torque_nm_q8_23;
    torque = (int32_t)q;
  }
  out->motor_torque_nm_q8_23 = torque;
  return 0;
}

static const ebike_plugin_descriptor kDescriptor = {
    sizeof(ebike_plugin_descriptor),
    EBIKE_PLUGIN_ABI_MAJOR,
    EBIKE_PLUGIN_ABI_MINOR,
    "gentle_ratio",
    "1.0.0",
    "motor torque = ratio x pedal torque above a cadence threshold (example plugin)",
    EBIKE_NUMERIC_FLOAT | EBIKE_NUMERIC_FIXED,
    kParamCount,
    kParams,
    gr_create,
    gr_destroy,
    gr_reset_f64,
    gr_step_f64,
    gr_reset_q,
    gr_step_q,
    EBIKE_DRIVETRAIN_TORQUE,
    NULL,
    NULL,
    NULL,
    NULL,
};

const ebike_plugin_descriptor* ebike_plugin_entry(void) { return &kDescriptor; }
