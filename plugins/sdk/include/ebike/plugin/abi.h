/* The strategy plugin ABI: the whole plugin SDK. A plugin is a shared object exporting one
 * C function, ebike_plugin_entry, that returns a pointer to a static descriptor. A third party
 * writes a plugin in plain C (C99) or C++ against this header alone.
 *
 * Conventions
 * - Versioning: EBIKE_PLUGIN_ABI_MAJOR changes on any incompatible change; the host refuses a
 *   plugin of another major. Minor versions only append fields at the end of the descriptor;
 *   struct_size says how much of it the plugin filled, so an older host reads a newer plugin's
 *   known prefix and a newer host sees which fields an older plugin lacks.
 * - Units and signs are those of the law interface (ebike/law/interface.hpp): SI units, positive
 *   torque drives forward, crank angle 0 at top dead centre of the right crank.
 * - Float numerics: doubles. Fixed numerics: raw Q words with the formats named in the field
 *   names (q8_23 = value × 2^23 in an int32; crank angle as a binary angle, one turn = 2^32).
 * - Threads: create/destroy run on the host's management thread and may allocate, block or take
 *   seconds; reset and step run on the control thread at the loop rate and must not allocate,
 *   block, do I/O or throw. A C++ plugin must catch everything inside its callbacks.
 * - Parameters are fixed for an instance's life: the host changes a parameter by creating a new
 *   instance with the new values and hot-swapping to it (seeded, so the change is bumpless).
 * - Return codes: 0 = ok; any other value is a fault (the host zeroes the output, reports it
 *   and falls back to its fallback strategy).
 * - Lifetime: strings and arrays in the descriptor are static; the host never unloads the
 *   library while an instance created from it exists.
 * - Drivetrains (ABI 1.1): a plugin drives one drivetrain kind. EBIKE_DRIVETRAIN_TORQUE (a hub
 *   or mid motor adding torque; every 1.0 plugin) uses reset_f64/step_f64/reset_q/step_q. An
 *   EBIKE_DRIVETRAIN_CVT plugin (the power-split CVT of seed 002: MG1 speed-controlled on the
 *   sun gear, MG2 torque-controlled in the front wheel) uses the *_cvt_* callbacks instead and
 *   leaves the torque ones NULL. Its input is the host's estimator output (the 10-state EKF),
 *   its output an MG1 target speed and an MG2 target torque; signs as ebike/cvt/drivetrain.hpp
 *   (positive = forward), fixed formats as ebike/fixed/cvt/signals.hpp. A 1.0 descriptor (too
 *   short to hold the drivetrain field) is a torque plugin.
 */
#ifndef EBIKE_PLUGIN_ABI_H
#define EBIKE_PLUGIN_ABI_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define EBIKE_PLUGIN_ABI_MAJOR 1
#define EBIKE_PLUGIN_ABI_MINOR 1
#define EBIKE_PLUGIN_ENTRY_SYMBOL "ebike_plugin_entry"
/* The largest descriptor a host accepts: a bigger struct_size is a corrupt plugin. */
#define EBIKE_PLUGIN_MAX_DESCRIPTOR_SIZE 4096u
#define EBIKE_PLUGIN_MAX_PARAMS 64u

/* Which numerics a plugin provides (bit flags). */
#define EBIKE_NUMERIC_FLOAT 1u
#define EBIKE_NUMERIC_FIXED 2u

typedef struct ebike_input_f64 {
  double pedal_torque_nm;
  double crank_angle_rad; /* [0, 2*pi) */
  double cadence_rad_s;
  double wheel_speed_mps;
  double dt_s;
  double est_rider_torque_nm; /* valid when estimate_valid */
  double est_gradient_rad;    /* valid when estimate_valid */
  uint8_t assist_level;       /* 0 = off .. 5 */
  uint8_t brake;
  uint8_t walk;
  uint8_t estimate_valid;
} ebike_input_f64;

typedef struct ebike_input_q {
  int32_t pedal_torque_nm_q8_23;
  uint32_t crank_angle_bam32; /* binary angle: one turn = 2^32 */
  int32_t cadence_rad_s_q8_23;
  int32_t wheel_speed_mps_q8_23;
  int32_t dt_s_q0_31;
  int32_t est_rider_torque_nm_q8_23;
  int32_t est_gradient_rad_q2_29;
  uint8_t assist_level;
  uint8_t brake;
  uint8_t walk;
  uint8_t estimate_valid;
} ebike_input_q;

typedef struct ebike_output_f64 {
  double motor_torque_nm;
} ebike_output_f64;

typedef struct ebike_output_q {
  int32_t motor_torque_nm_q8_23;
} ebike_output_q;

/* Bumpless hand-over: the last command that reached the motor and the last input. */
typedef struct ebike_seed_f64 {
  ebike_output_f64 last_command;
  ebike_input_f64 last_input;
} ebike_seed_f64;

typedef struct ebike_seed_q {
  ebike_output_q last_command;
  ebike_input_q last_input;
} ebike_seed_q;

/* ---- ABI 1.1: the CVT drivetrain ---------------------------------------------------------
 * Declared before the descriptor's 1.1 fields use them. */
#define EBIKE_DRIVETRAIN_TORQUE 0u
#define EBIKE_DRIVETRAIN_CVT 1u

/* Estimator modes (seed 002 sec. 5.3), as ebike::cvt::EstimatorMode. */
#define EBIKE_CVT_MODE_STANDSTILL 0u
#define EBIKE_CVT_MODE_CONSTANT_TORQUE 1u
#define EBIKE_CVT_MODE_SINE 2u

/* The host's estimate for one tick (ebike::cvt::Estimate) plus the rider's controls. */
typedef struct ebike_cvt_input_f64 {
  double cyclist_torque_nm; /* instantaneous rider torque at the crank */
  double cyclist_offset_nm; /* T_cyc,offset */
  double cyclist_max_nm;    /* T_cyc,max */
  double cyclist_phase_rad; /* phi */
  double crank_angle_rad;   /* [0, 2*pi) */
  double crank_speed_rad_s;
  double wheel_speed_rad_s; /* = planet carrier */
  double bike_speed_mps;
  double mg1_speed_rad_s;
  double gradient_rad; /* alpha_eq */
  double dt_s;
  uint32_t estimator_fault_bits;
  uint8_t estimator_mode; /* EBIKE_CVT_MODE_* */
  uint8_t estimate_valid;
  uint8_t assist_level; /* 0 = off .. 5 */
  uint8_t brake;
} ebike_cvt_input_f64;

typedef struct ebike_cvt_input_q {
  int32_t cyclist_torque_nm_q8_23;
  int32_t cyclist_offset_nm_q8_23;
  int32_t cyclist_max_nm_q8_23;
  int32_t cyclist_phase_rad_q3_28;
  uint32_t crank_angle_bam32; /* binary angle: one turn = 2^32 */
  int32_t crank_speed_rad_s_q8_23;
  int32_t wheel_speed_rad_s_q8_23;
  int32_t bike_speed_mps_q8_23;
  int32_t mg1_speed_rad_s_q12_19;
  int32_t gradient_rad_q2_29;
  int32_t dt_s_q0_31;
  uint32_t estimator_fault_bits;
  uint8_t estimator_mode;
  uint8_t estimate_valid;
  uint8_t assist_level;
  uint8_t brake;
} ebike_cvt_input_q;

typedef struct ebike_cvt_output_f64 {
  double mg1_speed_target_rad_s;
  double mg2_torque_target_nm;
} ebike_cvt_output_f64;

typedef struct ebike_cvt_output_q {
  int32_t mg1_speed_target_rad_s_q12_19;
  int32_t mg2_torque_target_nm_q8_23;
} ebike_cvt_output_q;

/* Bumpless hand-over: the last command that reached the motors and the last input. */
typedef struct ebike_cvt_seed_f64 {
  ebike_cvt_output_f64 last_command;
  ebike_cvt_input_f64 last_input;
} ebike_cvt_seed_f64;

typedef struct ebike_cvt_seed_q {
  ebike_cvt_output_q last_command;
  ebike_cvt_input_q last_input;
} ebike_cvt_seed_q;

typedef struct ebike_param_desc {
  const char* name; /* snake_case with the unit: "rated_torque_nm" */
  const char* description;
  double min_value;
  double max_value;
  double default_value;
} ebike_param_desc;

typedef struct ebike_plugin_descriptor {
  uint32_t struct_size; /* sizeof(ebike_plugin_descriptor) as the plugin was built */
  uint16_t abi_major;
  uint16_t abi_minor;
  const char* name;    /* unique strategy name: [a-z0-9_]+ */
  const char* version; /* the plugin's own version, e.g. "1.2.0" */
  const char* description;
  uint32_t numerics; /* EBIKE_NUMERIC_* flags */
  uint32_t param_count;
  const ebike_param_desc* params;

  /* Creates an instance for one numeric (one EBIKE_NUMERIC_* bit) with param_count values in
   * the order of params (each within its range). Returns NULL on failure and writes a message
   * into error (error_size bytes, NUL-terminated). */
  void* (*create)(uint32_t numeric, const double* param_values, uint32_t param_count, char* error,
                  size_t error_size);
  void (*destroy)(void* instance);
  /* Float numerics (required when numerics has EBIKE_NUMERIC_FLOAT). */
  int (*reset_f64)(void* instance, const ebike_seed_f64* seed);
  int (*step_f64)(void* instance, const ebike_input_f64* in, ebike_output_f64* out);
  /* Fixed numerics (required when numerics has EBIKE_NUMERIC_FIXED). */
  int (*reset_q)(void* instance, const ebike_seed_q* seed);
  int (*step_q)(void* instance, const ebike_input_q* in, ebike_output_q* out);

  /* ---- ABI 1.1 (present when struct_size covers them) ---- */
  uint32_t drivetrain; /* EBIKE_DRIVETRAIN_*; the torque callbacks above are NULL for CVT */
  /* CVT float numerics (required for a CVT plugin with EBIKE_NUMERIC_FLOAT). */
  int (*reset_cvt_f64)(void* instance, const ebike_cvt_seed_f64* seed);
  int (*step_cvt_f64)(void* instance, const ebike_cvt_input_f64* in, ebike_cvt_output_f64* out);
  /* CVT fixed numerics (required for a CVT plugin with EBIKE_NUMERIC_FIXED). */
  int (*reset_cvt_q)(void* instance, const ebike_cvt_seed_q* seed);
  int (*step_cvt_q)(void* instance, const ebike_cvt_input_q* in, ebike_cvt_output_q* out);
} ebike_plugin_descriptor;

/* The size of a 1.0 descriptor (everything up to step_q): what a 1.0 plugin reports. */
#define EBIKE_PLUGIN_DESCRIPTOR_SIZE_1_0 (offsetof(ebike_plugin_descriptor, step_q) + sizeof(void*))

typedef const ebike_plugin_descriptor* (*ebike_plugin_entry_fn)(void);

#if defined(_WIN32)
#define EBIKE_PLUGIN_EXPORT __declspec(dllexport)
#else
#define EBIKE_PLUGIN_EXPORT __attribute__((visibility("default")))
#endif

/* Every plugin defines exactly this function. */
EBIKE_PLUGIN_EXPORT const ebike_plugin_descriptor* ebike_plugin_entry(void);

#ifdef __cplusplus
}
#endif

#endif /* EBIKE_PLUGIN_ABI_H */
