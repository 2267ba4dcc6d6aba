// Fixed-point twin of the 10-state CVT EKF (ebike/cvt/ekf.hpp, seed 002 sec. 2.4.2, 3.1, 3.2,
// 5): the same algorithm step by step, in integers only. Explicit Euler, implicit Euler and
// Tustin (sec. 3.2.3-3.2.5), the exact ZOH (sec. 3.2.2; in the filter only with
// EBIKE_FIXED_CVT_ZOH=1, a native build's default; in the cross builds kZoh runs as Tustin: the
// codegen size budgets), and
// whole-turn angle re-basing; docs/cvt-estimator.md
// "Fixed point", "The exact ZOH in fixed point" and "Angle re-basing" have the derivations.
//
// Conventions
// - State x in the float filter's order and SI units (cvt::EkfState), each stored as a signed
//   64-bit Q31.32 word (value = raw / 2^32, range +-2^31, LSB 2.3e-10). Angles theta_sun and
//   theta_carrier are unwrapped radians (an hour at 60 rad/s is 2.2e5 rad, far below 2^31);
//   the state limits keep every other state far inside the range.
// - Covariance: per-state power-of-two scaling, P~_ij = P_ij 2^(c_i + c_j) stored in int64
//   (kCovScale below), c_i chosen so that variance_max_i 2^(2 c_i) <= 2^60: by Cauchy-Schwarz
//   every entry of a clamped P fits with 8x headroom. Covariance products take a 32-bit
//   mantissa for the derived factor (hA, h, gains) and are exact 64 x 32-bit products; the
//   model's are exact 64 x 64 -> 128-bit (ebike/fixed/wide.hpp: native where the compiler has
//   a 128-bit integer, 32-bit limbs elsewhere, bit-identical). All rounded to nearest and
//   saturated.
// - Measurement channel y has its own scale c_y (kChannelScale): s~ = s 2^(2 c_y).
// - Signs and frames as ebike/cvt/drivetrain.hpp; sample rate one step per control tick
//   (dt from the Measurement, 1 kHz nominal).
// - step() is noexcept, allocates nothing, has no floating point and no NaN: every operation
//   saturates. Constants come from the host (ebike/fixed/host/cvt_ekf_convert.hpp).
// - On x86-64 CPUs with AVX-512 the covariance and update passes run integer vector kernels
//   (ebike/fixed/cvt/ekf_simd.hpp), chosen at construction and bit-identical to the generic
//   loops, which every other CPU and target runs.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "ebike/fixed/cvt/signals.hpp"

namespace ebike::fixed::cvt {

inline constexpr std::size_t kEkfStates = 10;
inline constexpr std::size_t kEkfMeasurements = 5;
inline constexpr int kStateFrac = 32;  // Q31.32 states and model intermediates
inline constexpr int kGainFrac = 40;   // scaled Kalman gains k~ (Q23.40)
inline constexpr int kTurnFrac = 56;   // the re-basing constants per turn (Q7.56)
inline constexpr int kZohFrac = 48;    // the ZOH exponential's matrices (Q15.48)

using Wide = std::int64_t;  // a Q31.32 value unless a comment says otherwise
using EkfVector = std::array<Wide, kEkfStates>;
using EkfMatrix = std::array<std::array<Wide, kEkfStates>, kEkfStates>;

// c_i per state (same order as cvt::EkfState): sigma_max_i = sqrt(variance_max_i) of the float
// defaults is {100, 100, 1000, 100, 1000, 1000, 3.2, 1000, 1000, 1}; c_i = floor(log2(2^30 /
// sigma_max_i)). Variance LSB 2^(-2 c_i) is below every variance_min_i (worst: w_sun, 2^-40 =
// 9e-13 against 1e-10).
inline constexpr std::array<int, kEkfStates> kCovScale{23, 23, 20, 23, 20, 20, 28, 20, 20, 30};
// c_y per channel (crank, MG1 angle, MG1 speed, MG1 torque, MG2 torque): the largest s = h^T P h
// + r on a clamped P is 1.7e5, 1.4e5, 1.4e7, 1e6, 1e6; c_y keeps s 2^(2 c_y) below 2^60.
inline constexpr std::array<int, kEkfMeasurements> kChannelScale{21, 21, 18, 20, 20};

// Discretisation of the Jacobian (seed 002 sec. 3.2), the same enumerators and values as
// ebike::cvt::Discretisation. kZoh: the exact matrix exponential of the mechanical block in
// Q15.48 (kZohFrac, detail::zoh_exponential) when built with EBIKE_FIXED_CVT_ZOH=1 (a native
// build's default); otherwise it runs as Tustin, because the exponential puts core_fixed over its codegen size budgets
// (Cortex-M0+ and aarch64; docs/cvt-estimator.md "The exact ZOH in fixed point").
enum class Discretisation : std::uint8_t { kZoh, kExplicitEuler, kImplicitEuler, kTustin };
#ifndef EBIKE_FIXED_CVT_ZOH
#define EBIKE_FIXED_CVT_ZOH 0
#endif
inline constexpr bool kZohIsExact = EBIKE_FIXED_CVT_ZOH != 0;

// Fault bits: the same values as ebike::cvt::ekf_fault.
namespace ekf_fault {
inline constexpr std::uint32_t kNonFiniteMeasurement = 1U << 0;
inline constexpr std::uint32_t kGated = 1U << 1;
inline constexpr std::uint32_t kResync = 1U << 2;
inline constexpr std::uint32_t kVarianceClamped = 1U << 3;
inline constexpr std::uint32_t kStateClamped = 1U << 4;
inline constexpr std::uint32_t kBadDt = 1U << 5;
inline constexpr std::uint32_t kFilterReset = 1U << 6;  // never raised: no non-finite state
}  // namespace ekf_fault

// Channels the caller marks invalid (the host converter sets them for NaN / out-of-range float
// readings; a firmware sets them from its sensor plausibility checks). Bit i = channel i.
namespace ekf_invalid {
inline constexpr std::uint32_t kCrankAngle = 1U << 0;
inline constexpr std::uint32_t kMg1Angle = 1U << 1;
inline constexpr std::uint32_t kMg1Speed = 1U << 2;
inline constexpr std::uint32_t kMg1Torque = 1U << 3;
inline constexpr std::uint32_t kMg2Torque = 1U << 4;
}  // namespace ekf_invalid

// Every constant, precomputed on the host from cvt::EkfConfig (Q31.32 unless stated).
struct EkfConstants {
  // Model (drivetrain.hpp): M^-1, gear factors dQ/dT_cyc, 1/K_ms, wheel radius.
  Wide i11 = 0, i12 = 0, i22 = 0, gs = 0, gc = 0, inv_kms = 0, k_ms = 0, wheel_radius_m = 0;
  // Wilberts load with the radius folded in: mg r, mg c_r r, c_v r, rho c_x A r (and half).
  Wide mg_r = 0, mg_cr_r = 0, cv_r = 0, cxa_r = 0, half_cxa_r = 0;
  // Jacobian coefficients: rows 2, 3 of A on the rider torque, i11 gs + i12 gc and
  // i12 gs + i22 gc, and on T_MG1, i11 / K_ms and i12 / K_ms.
  Wide a_sun_tcyc = 0, a_carrier_tcyc = 0, a_sun_mg1 = 0, a_carrier_mg1 = 0;
  Wide inv_static_band = 0;  // 1 / static_band_mps
  // Angle re-basing (float EkfConfig::rebase_above_rad): the threshold, and the sun / carrier
  // travel of one MG1 turn and the carrier travel of one crank turn, Q7.56 (kTurnFrac).
  Wide rebase_above_rad = 0, sun_per_mg1_turn = 0, carrier_per_mg1_turn = 0,
       carrier_per_crank_turn = 0;
  // Initialisation: theta_carrier = a theta_crank + b theta_sun; T_off = t T_mg1.
  Wide carrier_from_crank = 0, carrier_from_sun = 0, offset_from_mg1 = 0;
  // Filter tuning, scaled: q~_i = q_i 2^(2 c_i) (per second), r~_y = r_y 2^(2 c_y),
  // initial / min / max variances 2^(2 c_i) (raw int64, no fraction bits beyond the scale).
  std::array<Wide, kEkfStates> process_density{};
  std::array<Wide, kEkfMeasurements> measurement_variance{};
  std::array<Wide, kEkfStates> initial_variance{};
  std::array<Wide, kEkfStates> variance_min{};
  std::array<Wide, kEkfStates> variance_max{};
  std::array<Wide, kEkfStates> state_limit{};
  // Low-speed bias of the sensorless MG1 speed / torque: 1 / low_speed_rad_s (Q31.32) and
  // sigma^2 2^(2 c_y) of channels 2 and 3.
  Wide inv_low_speed = 0, low_speed_speed_variance = 0, low_speed_torque_variance = 0;
  Wide gate_nis = 0;
  std::uint32_t resync_after_rejects = 100;
  Wide sine_enter_nm = 0, sine_exit_nm = 0, sine_exit_max_s = 0, v_min_mps = 0;
  Wide phase_default_rad = 0, dt_nominal_s = 0, dt_max_s = 0;
  bool mg2_fitted = true;
  Discretisation scheme = Discretisation::kExplicitEuler;
};

namespace detail {
// round(a b / 2^shift), saturated to +-(2^63 - 1); shift < 0 shifts left. Exact 128-bit
// product (wide.hpp mul_shift_mag).
Wide mul_shift(Wide a, Wide b, int shift) noexcept;
// Unwrapped binary-angle counts (2^32 per turn) to Q31.32 radians, and radians to a wrapped
// BinaryAngle.
Wide counts_to_rad(Wide counts) noexcept;
BinaryAngle rad_to_angle(Wide rad) noexcept;
// An entry of hA~ (the scaled F minus I) as a signed 31-bit mantissa: value m 2^-shift,
// multiplying state col.
struct FEntry {
  std::int32_t m = 0;
  int shift = 0;
  std::uint32_t col = 0;
};
// A covariance-update factor as a 31-bit mantissa m (in an int64) with the right shift of its
// product and that shift's rounding constant.
struct Term {
  std::int64_t m = 0;
  int shift = 0;
  std::int64_t half = 0;
};
// A measurement coefficient as an unsigned 32-bit mantissa and a sign mask (0 or -1).
struct HEntry {
  std::uint32_t mag = 0;
  std::int64_t neg_mask = 0;
  int shift = 0;
  std::uint32_t col = 0;
};
// The Joseph rank-two correction's operands per state index, for the tests of the rank-two
// kernels (ebike/fixed/cvt/ekf_simd.hpp joseph_rank2_* has the formula): mantissas um, zm, their
// right shifts us, zs and rounding constants uh, zh, and the block gain k; zero for a pinned
// state.
struct JosephOperands {
  std::array<std::int64_t, kEkfStates> um{}, us{}, uh{}, zm{}, zs{}, zh{}, k{};
};
struct EkfKernelAccess;  // ebike/fixed/cvt/ekf_simd.hpp: the tests' path switch
// Into [-pi, pi] (unchanged inside).
Wide wrap_pi(Wide rad) noexcept;
using Mat4 = std::array<std::array<Wide, 4>, 4>;
// Exact ZOH of the mechanical block (seed 002 sec. 3.2.2): A_m = [[0, I], [a2; a3]] with a2, a3
// rows 2, 3 of A over the states 0..3 (Q31.32) and h (Q31.32). Out, in Q15.48 (kZohFrac):
// e1 = e^{A_m h} - I and g = Gamma_m / h (Gamma_m = int_0^h e^{A_m s} ds). x and t are
// scratch. Balanced by the power-of-two similarity D = diag(2^-b, 2^-b, 1, 1) to a norm
// ||D^-1 A_m h D||_inf <= 1/2 (every riding state at 1 kHz), then Taylor to an order chosen from
// that norm, in Q2.61; otherwise scaling and squaring to ||A_m h 2^-s||_inf <= 1/2 and the fixed
// order kZohOrder. Saturates (never wraps) where e^{A_m h} leaves Q15.48. The bounds are in
// docs/cvt-estimator.md "The exact ZOH in fixed point"; core_fixed/src/cvt_ekf.cpp defines it
// in the EBIKE_FIXED_CVT_ZOH build only, and the test checks it against the float
// ekf_discretise on random states.
inline constexpr int kZohOrder = 12;  // the scaling-and-squaring path's Taylor order
#if EBIKE_FIXED_CVT_ZOH
// Out: e1 = e^{A_m h} - I and g = Gamma_m / h (Q15.48); x and t are scratch. One struct, so
// that the call has <= 6 arguments in registers (a stack argument makes the caller's frame
// dynamic for codegen.assistd_tick_callgraph).
struct ZohMats {
  Mat4 e1{}, g{}, x{}, t{};
  // Reporting only (the tests), set on every call: which path ran, its balancing shift b
  // (balanced; 0 otherwise) and its squarings s (scaled; 0 otherwise).
  bool balanced = false;
  int b = 0;
  int s = 0;
};
void zoh_exponential(const EkfVector& a2, const EkfVector& a3, Wide h, ZohMats& z) noexcept;
#endif
}  // namespace detail

class Ekf {
 public:
  explicit Ekf(const EkfConstants& constants) noexcept;

  void reset() noexcept;
  // One predict + update; invalid_channels: ekf_invalid bits. Never allocates, never throws.
  Estimate step(const Measurement& m, std::uint32_t invalid_channels = 0) noexcept;

  // Q31.32 state and scaled covariance (P~ = D P D, D = diag(2^kCovScale)).
  [[nodiscard]] const EkfVector& state() const noexcept { return x_; }
  [[nodiscard]] const EkfMatrix& scaled_covariance() const noexcept { return p_; }
  [[nodiscard]] EstimatorMode mode() const noexcept { return mode_; }
  [[nodiscard]] bool initialised() const noexcept { return initialised_; }
  [[nodiscard]] std::uint32_t latched_faults() const noexcept { return latched_; }
  // Normalised innovation squared per channel, Q31.32 (0 when not used this step).
  [[nodiscard]] const std::array<Wide, kEkfMeasurements>& last_nis() const noexcept { return nis_; }
  // How often the angles were re-based since construction or the last reset().
  [[nodiscard]] std::uint32_t rebase_count() const noexcept { return rebases_; }

 private:
  void build_rows() noexcept;
  void initialise(Wide crank_rad, Wide mg1_rad, const Measurement& m, bool mg2_ok) noexcept;
  void predict(Wide h) noexcept;
  void propagate_covariance(Wide h) noexcept;
  void model_step() noexcept;
  void implicit_transition(Wide h) noexcept;
  void zoh_transition(Wide h) noexcept;
  void build_transition(Wide h, Wide dload_dw, Wide dload_da) noexcept;
  void joseph(int sh) noexcept;
  // Gain and state step of one channel; returns the covariance gain's shift for joseph(), -1
  // when the channel was not used, or kCovarianceUpdated (< -1) where the vector kernel has
  // done joseph()'s work as well.
  static constexpr int kCovarianceUpdated = -2;
  [[nodiscard]] int update_scalar(std::size_t channel, Wide innovation, std::uint32_t nh,
                                  std::uint32_t& faults, Wide extra_variance) noexcept;
  void correct(const Measurement& m, std::uint32_t invalid_channels, Wide crank_u, Wide mg1_u,
               std::uint32_t& faults) noexcept;
  void update_modes(Wide h) noexcept;
  void set_mode(EstimatorMode mode) noexcept;
  void fold_sine_into_offset() noexcept;
  void pin(std::size_t i, Wide value) noexcept;
  void condition(std::uint32_t& faults) noexcept;
  void rebase_angles() noexcept;
  [[nodiscard]] Wide crank_angle() const noexcept;
  [[nodiscard]] Wide cyclist_torque() const noexcept;
  [[nodiscard]] Estimate make_estimate(std::uint32_t faults) const noexcept;

  EkfConstants k_;
  EkfVector x_{};
  EkfMatrix p_{};
  // predict()'s hA~ rows and F P rows: members, not locals, to keep step() within the
  // Cortex-M0+ stack budget of the codegen check.
  std::array<std::array<detail::FEntry, kEkfStates>, 4> fe_{};
  std::array<std::uint32_t, 4> fn_{};
  std::array<EkfVector, 4> t_{};
  EkfVector u_{}, kg_{}, z_{};                 // update_scalar()'s P h and z; fold's g and g^T P
  std::array<std::int32_t, kEkfStates> kq_{};  // update_scalar()'s block gain mantissas
  std::array<detail::Term, kEkfStates> um_{}, zm_{};  // and u~, z~ as mantissas
  std::array<std::array<detail::HEntry, 2>, kEkfMeasurements> hm_{};
  std::array<std::uint8_t, kEkfStates> live_{};  // unpinned states, ascending
  std::size_t n_live_ = 0;
  std::array<bool, kEkfStates> active_{};
  std::array<bool, kEkfStates> pinned_{};
  std::array<Wide, kEkfMeasurements> nis_{};
  std::array<std::uint32_t, kEkfMeasurements> rejects_{};
  Wide crank_counts_ = 0, mg1_counts_ = 0;  // unwrapped sensor angles, 2^32 per turn
  std::uint32_t crank_prev_ = 0, mg1_prev_ = 0;
  bool crank_started_ = false, mg1_started_ = false;
  EstimatorMode mode_ = EstimatorMode::kStandstill;
  std::uint32_t latched_ = 0;
  std::uint32_t steps_since_init_ = 0;
  Wide half_turn_sum_ = 0, half_turn_travel_ = 0, half_turn_mean_nm_ = 0, below_exit_time_s_ = 0;
  Wide dload_dw_ = 0, dload_da_ = 0;  // model_step()'s load slopes for build_transition()
  std::array<Wide, 4> fx_{};          // and f(x) on the mechanical states
  // implicit_transition()'s N - I, W and state step (members: the M0+ stack budget).
  std::array<std::array<Wide, 4>, 4> n_{};
  std::array<std::array<Wide, 2>, 2> w_{}, wp_{}, wm_{};
  std::array<Wide, 4> dx_{};
#if EBIKE_FIXED_CVT_ZOH
  detail::ZohMats zoh_{};  // zoh_transition()'s e^X - I, Gamma / h and scratch (not on the stack)
#endif
  Wide torque_cache_ = 0;  // T_cyc of the current state, when torque_cached_
  bool torque_cached_ = false;
  std::uint32_t rebases_ = 0;
  bool initialised_ = false;
  // Rows 0, 1 of the implicit schemes' F~ - I: beta 2^(c_r - c_(r+2)) times row r + 2 (m = 0:
  // not used; explicit Euler and the ZOH).
  std::array<detail::FEntry, 2> fb_{};  // last: Thumb-1 load offsets of the others
#if defined(__x86_64__)
  // The AVX-512 kernels (ebike/fixed/cvt/ekf_simd.hpp), chosen once at construction from the
  // CPU's feature bits; bit-identical to the generic loops. x86-64 only.
  friend struct detail::EkfKernelAccess;
  std::uint32_t live_mask_ = 0;        // bit i: state i unpinned (live_ as a mask)
  std::uint32_t active_mask_ = 0;      // bit i: state i unpinned and active
  std::array<Wide, kEkfStates> qh_{};  // Q h of propagate_covariance() for the step h = qh_step_
  Wide qh_step_ = 0;                   // (0: none yet; h > 0 always)
  // OR of |P~_ij| over the upper triangle as the last vector Joseph update left it, within one
  // correct() (< 0: not known); lets the next update drop the saturation (ekf_simd.hpp).
  Wide p_mag_ = -1;
  // Tests only (detail::EkfKernelAccess::disable_passes()): update passes forced to their
  // generic loops while simd_ holds (bits detail::kPass*).
  std::uint32_t simd_off_ = 0;
  bool simd_ = false;
#endif
};

}  // namespace ebike::fixed::cvt
