// Vector kernels of the fixed CVT EKF (ebike/fixed/cvt/ekf.hpp) for x86-64 with AVX-512,
// selected at run time, and the generic kernels they replace, exposed for the tests
// (tests/cvt/ekf_simd_test.cpp). docs/cvt-estimator.md "Vector kernels (x86-64)".
//
// Conventions
// - Integer arithmetic only (vpmuldq / vpmuludq 32 x 32 -> 64-bit products, 64-bit adds and
//   shifts): every vector kernel gives bit for bit the result of its generic twin, saturation
//   included. No floating-point type or instruction.
// - The project builds for the baseline x86-64 ISA: the kernels are compiled with GCC's
//   target("avx512f,avx512cd,avx512vl") attribute and the filter calls them only where simd_supported()
//   (the CPU's own feature bits, __builtin_cpu_supports) says so; it keeps the generic path on any
//   other CPU. Ekf chooses once, at construction. aarch64 and the Cortex-M targets have no
//   vector path (their size budgets) and never see these declarations.
// - Covariance layout as Ekf: P~ row-major 10 x 10 int64 (EkfMatrix), exactly symmetric.
#pragma once

#include <array>
#include <cstdint>

#include "ebike/fixed/cvt/ekf.hpp"

#if defined(__x86_64__)
#define EBIKE_FIXED_EKF_SIMD 1
#else
#define EBIKE_FIXED_EKF_SIMD 0
#endif

namespace ebike::fixed::cvt::detail {

#if EBIKE_FIXED_EKF_SIMD
// True where the CPU runs the AVX-512 kernels (avx512f, avx512cd and avx512vl).
bool simd_supported() noexcept;

// The Joseph rank-two correction of one scalar update (Ekf::joseph()), per state index: state i
// carries u~_i = um[i] 2^(sh - us[i]) and z~_i = zm[i] 2^(sh - zs[i]) as 31-bit mantissas and
// the block gain K_i (|K_i| < 2^31) (JosephOperands, ekf.hpp); a pinned state has
// um = zm = k = 0. For i <= j:
//   P~_ij = sub(P~_ij, ((um_i K_j + uh_i) >> us_i) + ((zm_j K_i + zh_j) >> zs_j)),
// uh, zh = 2^(shift-1) (0 for shift 0), 0 <= shifts <= 63, sub saturating to +-(2^63 - 1). Only
// the upper triangle (i <= j) is read and written; the entries below the diagonal are left as
// they are (Ekf mirrors them once after its five updates).
// (The filter runs the rank-two core through joseph_update_*() below; these two drive it with
// free operands, saturating ones included, for the tests.)
void joseph_rank2_generic(EkfMatrix& p, const JosephOperands& o) noexcept;
void joseph_rank2_avx512(EkfMatrix& p, const JosephOperands& o) noexcept;
// The whole fast path of Ekf::joseph() on the live states (bit i of live_mask): u~, z~ and the
// gains K (update_scalar()), the shift sh of the covariance gain. If some |u~_i| or |z~_i| is
// 2^(31 + sh) or more it returns false and changes nothing (the caller's saturating loop then
// runs); otherwise it splits u~, z~ into the mantissas above and applies the rank-two
// correction to the upper triangle.
// p_mag (AVX-512 only): in, the OR of |P~_ij| over p's upper triangle, or < 0 if not known (the
// kernel then computes it); out, the same for the new upper triangle where it returns true. With
// it and the operands' bit lengths the kernel proves, once per update, that no difference can
// overflow and then drops the saturation (same values: the proof is in cvt_ekf_simd.cpp).
// The live states and sh travel as one word (JosephShape): at most six arguments, all in
// registers, so that the callers keep static frames (codegen.assistd_tick_callgraph: GCC counts
// a stack-passed argument as a dynamic adjustment).
struct JosephShape {
  std::uint32_t live_mask;
  int sh;
};
bool joseph_update_generic(EkfMatrix& p, const EkfVector& u, const EkfVector& z,
                           const std::array<std::int32_t, kEkfStates>& kq,
                           JosephShape shape) noexcept;
bool joseph_update_avx512(EkfMatrix& p, const EkfVector& u, const EkfVector& z,
                          const std::array<std::int32_t, kEkfStates>& kq, JosephShape shape,
                          std::int64_t& p_mag) noexcept;

// The first stage of propagate_covariance()'s unsaturated path over all ten columns:
// T~_ij = P~_ij + sum_e round(P~_(col_e) j m_e 2^-shift_e) (+ beta' T~_(i+2) j on rows 0, 1
// when fb[i].m != 0), rows in the order 2, 3, 0, 1, plain (wrapping) sums, every shift in
// [33, 64]. Returns whether every P~ word read is below 2^57 in magnitude (the bound of the
// fast path: then no sum can have wrapped). Pinned columns (zero in P~) give zero.
using FRows = std::array<std::array<FEntry, kEkfStates>, 4>;
bool propagate_rows_generic(const EkfMatrix& p, std::array<EkfVector, 4>& t, const FRows& fe,
                            const std::array<std::uint32_t, 4>& fn,
                            const std::array<FEntry, 2>& fb) noexcept;
bool propagate_rows_avx512(const EkfMatrix& p, std::array<EkfVector, 4>& t, const FRows& fe,
                           const std::array<std::uint32_t, 4>& fn,
                           const std::array<FEntry, 2>& fb) noexcept;
// update_scalar()'s passes over the states (its loops are the generic twins; the whole-filter
// test compares the two paths):
// - u~ = P~ h for one measurement row (the column entries read from the upper triangle, as
//   during correct()); false where a coefficient's shift is outside [32, 64] (nothing written);
// - the state step x_i = add(x_i, mul_u32(negate_if(u~_i, nu_sign), w_mag, shift_base + c_i))
//   on the active states; false (nothing written) unless every such shift is in [33, 64];
// - the block gain K and z~ = sub(u~, mul_s32(s~, K, sh)) (every branch of mul_s32); returns
//   sh, or -1 (nothing written) where t > 64 (the generic loop's zero-gain branch).
bool u_row_avx512(const EkfMatrix& p, const std::array<HEntry, 2>& hr, std::uint32_t nh, bool unit,
                  EkfVector& u) noexcept;
bool state_step_avx512(EkfVector& x, const EkfVector& u, std::uint32_t active_mask,
                       std::int64_t nu_sign, std::uint32_t w_mag, int shift_base) noexcept;
bool state_step_generic(EkfVector& x, const EkfVector& u, std::uint32_t active_mask,
                        std::int64_t nu_sign, std::uint32_t w_mag, int shift_base) noexcept;
// (Its scalars in one struct, for the same reason as JosephShape.)
struct GainInputs {
  std::uint32_t active_mask;
  int n;
  std::uint64_t big_r;
  std::int64_t s;
  std::uint32_t live_mask = 0;  // gains_joseph_avx512() only
};
int gains_avx512(const EkfVector& u, const GainInputs& in, std::array<std::int32_t, kEkfStates>& kq,
                 EkfVector& z) noexcept;
// (The generic twins of the state step and the gains: update_scalar()'s loops over every state
// of the masks, with the kernels' contracts; cvt_ekf.cpp, for the tests.)
int gains_generic(const EkfVector& u, const GainInputs& in,
                  std::array<std::int32_t, kEkfStates>& kq, EkfVector& z) noexcept;
// gains_avx512() and then joseph_update_avx512() on the live states (in.live_mask) with the
// shift it returned, u~, z~ and K kept in registers between the two (no store-to-load and no
// reloads, the Joseph decision as a vector compare). sh = -1 where gains_avx512() declines
// (nothing written); otherwise K and z~ are written as by gains_avx512(), and applied says
// whether the Joseph update was (as joseph_update_avx512() returns; where not, P~ and p_mag are
// unchanged and the caller's joseph(sh) runs its saturating loop).
struct GainsJoseph {
  int sh;
  bool applied;
};
GainsJoseph gains_joseph_avx512(EkfMatrix& p, const EkfVector& u, const GainInputs& in,
                                std::array<std::int32_t, kEkfStates>& kq, EkfVector& z,
                                std::int64_t& p_mag) noexcept;

// update_scalar() / joseph() passes that a test can force back to their generic loops on the
// vector path (EkfKernelAccess::disable_passes()): the measurement row, the state step, the
// gains (then joseph() runs its vector kernel on its own) and the Joseph update (then the gains
// kernel runs without it and joseph() its generic loops on the upper-triangle P~).
constexpr std::uint32_t kPassURow = 1U, kPassStateStep = 2U, kPassGains = 4U, kPassJoseph = 8U;

// Test access: which path an Ekf runs, and forcing one (true is ignored where
// !simd_supported()); and single passes of the vector path forced generic (kPass* bits), so
// that each generic loop also runs between vector passes, where P~ holds only its upper
// triangle.
struct EkfKernelAccess {
  static bool uses_simd(const Ekf& e) noexcept { return e.simd_; }
  static void use_simd(Ekf& e, bool on) noexcept { e.simd_ = on && simd_supported(); }
  static void disable_passes(Ekf& e, std::uint32_t passes) noexcept { e.simd_off_ = passes; }
};
#endif

}  // namespace ebike::fixed::cvt::detail
