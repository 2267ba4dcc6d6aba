// The derived float-vs-fixed tolerance of every law of the cores (the 16 law pairs of the
// harness; their built-in plugins run exactly these laws): the largest |float − fixed| of the
// law output on one sample, and the limiter's share of the motor output. One table for the
// equivalence suite (tests/equivalence, the core laws through the harness) and for
// ebike-plugin-check, whose default it is for a plugin that computes one of these laws bit for
// bit (docs/plugins.md, "The checker": the identity check, why a table and not a descriptor
// field).
//
// Conventions
// - N·m, absolute, per sample (1 kHz tick). Both numerics hold the same parameter values
//   (harness::quantised, or the checker's 2^-15 snap), so a bound covers arithmetic only.
// - The laws are replayed open loop (the fixed chain gets the float chain's inputs): bounds that
//   accumulate are derived for the longest shipped scenario, 70 s (core_float/scenarios), with
//   the cores' default parameters and each scenario's own assist-level schedule: the set-up
//   of tests/equivalence. ebike-plugin-check grants a bound only in that set-up (no --param,
//   no --assist-level, snapped parameters, every ride <= kLawToleranceMaxRideS) and only to a
//   plugin whose outputs are the core law's bit for bit (docs/plugins.md, "The checker").
// - Keys are the law names of the cores (flt::AllLaws / harness::law_names()), which are the
//   built-in law plugins' names (noassist and cvt_cadence are not laws of this table).
//   Header-only, no dependencies, no floating-point arithmetic at run time (constants only).
//
// Derivations (q = Q8_23 LSB = 2^-23 N·m; details in docs/laws.md, docs/observer-laws.md,
// docs/chen-lmi.md, docs/safety.md):
// - 1e-6 for one or two rounded products (torque, proportional, cadence); 1e-5 for the ratio
//   laws (sppt/dppt/cgpt: one rounded division scaled by 45 N·m ≈ 26 q, plus the hand-over blend
//   ≤ 1.5e-5 N·m) and emtb (≤ 39 q); 5e-5 for the power laws (Q16_15 power ≈ 8e-5 W divided by
//   ω ≥ 2.86 rad/s); 1.5e-5 for the constant laws (exact constants; the hand-over blend only).
// - lmi (Chen): an integrator replayed open loop. Per tick its Q6_25 integral differs by
//   ≤ 0.5 LSB (1.5e-8) + k2 × (0.5 LSB of Q2_29 + |Δx1|·dt) ≤ 1.7e-8 N·m, so after 70 000 ticks
//   ≤ 1.19e-3 N·m; plus |k1| × 1.1e-5 m/s from the v_d low-pass (0.5 LSB of Q4_27 per tick /
//   (rate·dt)) and 1.6e-5 N·m of eq (10) and the hand-over: 1.3e-3 N·m.
// - Fan (docs/observer-laws.md, "Float vs fixed"). dob: the Q-filter states stick within
//   0.5 LSB / (increment coefficient): M_eq × 3.0e-5 m/s² + B_v × 6e-5 m/s + 6e-5 N = 3.6e-3 N
//   of bias b; replayed open loop, the law's own feedback (U → observer, 1/(1 − Q) ≈ 1/(2s))
//   integrates it at ½ per second: ≤ b·T/2 = 0.126 N over T = 70 s, × r_F 0.35 = 4.4e-2.
//   rc_time: per 0.05 s sample δ ≤ 1.6e-5 N (e in Q1_30 × K_rr ≤ 2.26e3); the internal model
//   (poles on the unit circle) replayed open loop adds at most n·δ/(2 sin ω_h), n ≤ 1400
//   samples (70 s), ω_h ≥ π/40: 0.143 N × 0.35 = 5e-2. rc_angle: per sector δ ≤ 1.2e-4 N
//   (Q4_27 high-pass, Q1_30 e, × 1/b_c 3.6e3), repeated once per turn through q (|q| ≤ 1):
//   ≤ 140 turns in 70 s → 1.7e-2 N, + γ·u 1.8e-4 N: × 0.35 = 6e-3.
// - The limiter (docs/safety.md): every tick of a slew ramp rounds rate × dt once (≤ 0.5 q), and
//   a full ramp lasts ≤ 1000 ticks at 50 N·m/s → ≤ 500 q = 6e-5 N·m; the fade and the power cap
//   add ≤ 2e-5 N·m: 1e-4 N·m on top of the law's bound for the limited motor output.
#pragma once

#include <array>
#include <optional>
#include <string_view>

namespace ebike::harness {

struct LawTolerance {
  std::string_view law;
  double law_nm;  // |float − fixed| of the law output, per sample
};

// The longest ride the accumulating bounds (lmi, dob, rc_time, rc_angle) are derived for, s.
inline constexpr double kLawToleranceMaxRideS = 70.0;

// The limited motor output may differ by the law's bound plus this (the limiter's arithmetic).
inline constexpr double kLimiterToleranceNm = 1e-4;

inline constexpr std::array<LawTolerance, 16> kLawTolerances{{
    {"nmt", 1.5e-5},
    {"ct", 1.5e-5},
    {"sppt", 1e-5},
    {"dppt", 1e-5},
    {"cgpt", 1e-5},
    {"proportional", 1e-6},
    {"power", 5e-5},
    {"torque", 1e-6},
    {"cadence", 1e-6},
    {"emtb", 1e-5},
    {"hybrid", 5e-5},
    {"walk", 1.5e-5},
    {"dob", 4.5e-2},
    {"rc_time", 5e-2},
    {"rc_angle", 6e-3},
    {"lmi", 1.3e-3},
}};

// The derived law-output tolerance of a law of the cores; nullopt for any other name.
[[nodiscard]] constexpr std::optional<double> law_tolerance_nm(std::string_view law) noexcept {
  for (const LawTolerance& t : kLawTolerances) {
    if (t.law == law) return t.law_nm;
  }
  return std::nullopt;
}

}  // namespace ebike::harness
