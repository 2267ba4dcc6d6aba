// Deliberately bad input: a float multiply, which on a Cortex-M0+ (no FPU, soft-float ABI)
// becomes a call to libgcc's __aeabi_fmul, which extern_check.sh must reject.
float scale(float raw, float gain) { return raw * gain; }
