// Fixed-point twin of the 10-state EKF (ebike/fixed/cvt/ekf.hpp); mirrors core_float/src/
// cvt_ekf.cpp step by step. Scalings, product bounds and derivations: docs/cvt-estimator.md.
#include "ebike/fixed/cvt/ekf.hpp"

#include <bit>

#include "ebike/fixed/cvt/ekf_simd.hpp"

#include "ebike/fixed/sqrt.hpp"
#include "ebike/fixed/trig.hpp"
#include "ebike/fixed/wide.hpp"

namespace ebike::fixed::cvt {
namespace {

constexpr Wide kMax = 0x7FFFFFFFFFFFFFFFLL;  // symmetric range: -kMax .. kMax
constexpr Wide kOne = Wide{1} << kStateFrac;
constexpr Wide kPi = 13493037705LL;                   // round(pi 2^32)
constexpr Wide kTwoPiQ60 = 7244019458077122842LL;     // round(2 pi 2^60)
constexpr Wide kInvTwoPiQ63 = 1467945251641000613LL;  // round(2^63 / (2 pi))

// State indices (cvt::EkfState).
constexpr std::size_t kThetaSun = 0, kThetaCarrier = 1, kOmegaSun = 2, kOmegaCarrier = 3,
                      kCycOffset = 4, kCycMax = 5, kCycPhase = 6, kTorqueMg1 = 7, kTorqueMg2 = 8,
                      kGradient = 9;

// Saturating to the symmetric range. On 64-bit hosts with the overflow flag (a sum of exactly
// -2^63 is no overflow but is outside the range); on the 32-bit targets by comparison, which
// is 2 KB smaller in Thumb-1 (the codegen size budget).
#if defined(__SIZEOF_POINTER__) && __SIZEOF_POINTER__ == 8
Wide add(Wide a, Wide b) noexcept {
  Wide r = 0;
  if (__builtin_add_overflow(a, b, &r)) return b > 0 ? kMax : -kMax;
  return r < -kMax ? -kMax : r;
}
Wide sub(Wide a, Wide b) noexcept {
  Wide r = 0;
  if (__builtin_sub_overflow(a, b, &r)) return b < 0 ? kMax : -kMax;
  return r < -kMax ? -kMax : r;
}
#else
Wide add(Wide a, Wide b) noexcept {
  if (b > 0 && a > kMax - b) return kMax;
  if (b < 0 && a < -kMax - b) return -kMax;
  return a + b;
}
Wide sub(Wide a, Wide b) noexcept { return add(a, -b); }
#endif

Wide abs_w(Wide a) noexcept { return a < 0 ? -a : a; }
Wide clamp_abs(Wide v, Wide lim) noexcept { return v > lim ? lim : (v < -lim ? -lim : v); }

// Q1_30 trig result to Q31.32 (exact).
Wide q32(Q1_30 v) noexcept { return Wide{v.raw()} * 4; }

// sin and cos in Q31.32. Out of line with the native 128-bit product: trig.hpp's sin is then
// small enough for the compiler to inline it into every caller (+3.8 KB on aarch64, the size
// budget); on the 32-bit targets the compiler's choice (one shared sin, ~0.5 KB smaller there).
#if EBIKE_FIXED_NATIVE_WIDE
[[gnu::noinline]] Wide sin_q32(BinaryAngle a) noexcept { return q32(sin(a)); }
[[gnu::noinline]] Wide cos_q32(BinaryAngle a) noexcept { return q32(cos(a)); }
#else
Wide sin_q32(BinaryAngle a) noexcept { return q32(sin(a)); }
Wide cos_q32(BinaryAngle a) noexcept { return q32(cos(a)); }
#endif

// round(a 2^frac / b) for b > 0, a >= 0 small enough; both operands normalised so that the
// 64-bit division keeps >= 30 significant bits (the mode thresholds and the variance band
// need no more).
Wide div_q(Wide a, Wide b, int frac) noexcept {
  if (b <= 0) return kMax;
  const bool negative = a < 0;
  auto ua = static_cast<std::uint64_t>(negative ? -a : a);
  auto ub = static_cast<std::uint64_t>(b);
  int shift = frac;
  const int room = std::countl_zero(ua) - 1;  // keep ua < 2^63
  const int left = room < shift ? room : shift;
  ua <<= left;
  shift -= left;
  while (shift > 0 && ub > 1) {
    ub = (ub + 1) >> 1;
    --shift;
  }
  if (shift > 0) return negative ? -kMax : kMax;
  const std::uint64_t q = (ua + ub / 2) / ub;
  const auto r = static_cast<Wide>(q > static_cast<std::uint64_t>(kMax) ? kMax : q);
  return negative ? -r : r;
}

template <QFormat Out>
Out to_q(Wide v) noexcept {
  return Out::from_raw(ebike::fixed::detail::rescale(v, kStateFrac - Out::frac_bits));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Wide arithmetic

namespace {

// The body of detail::mul_shift, inlined into the filter's loops (perf: the call was 60 % of
// the step).
// Forced inline only on 64-bit hosts: on the 32-bit Cortex-M builds the 128-bit emulation is
// large, and a call per product keeps the text within the codegen size budget.
#if defined(__SIZEOF_POINTER__) && __SIZEOF_POINTER__ == 8
#define EBIKE_EKF_INLINE [[gnu::always_inline]] inline
#else
#define EBIKE_EKF_INLINE [[gnu::noinline, gnu::noclone]]
#endif
// Specialisations that cost code size, only on x86-64 (the development and simulation host,
// which has no size budget): the all-states-live case of the covariance loops, the
// unsaturated fast path of propagate_covariance(), the state step's product inlined, and the
// implicit schemes' transition optimised for speed. aarch64 and the Cortex-M targets are
// budgeted (codegen_checks/budgets.txt) and keep the generic loops, the rare-path attribute
// and the out-of-line kernels; the results are bit-identical on every target.
#if defined(__x86_64__)
#define EBIKE_EKF_SPECIALISE 1
#define EBIKE_EKF_IMPLICIT_COLD
#else
#define EBIKE_EKF_SPECIALISE 0
#define EBIKE_EKF_IMPLICIT_COLD [[gnu::cold]]  // optimised for size (the budgets)
#endif
EBIKE_EKF_INLINE Wide mul_shift_inline(Wide a, Wide b, int shift) noexcept {
  // Pinned rows and columns of P and the sparse F make zero operands common.
  if (a == 0 || b == 0) return 0;
  const bool negative = (a < 0) != (b < 0);
  const std::uint64_t ua =
      a < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(a) : static_cast<std::uint64_t>(a);
  const std::uint64_t ub =
      b < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(b) : static_cast<std::uint64_t>(b);
  const auto r = static_cast<Wide>(ebike::fixed::detail::mul_shift_mag(ua, ub, shift));
  return negative ? -r : r;
}

}  // namespace

#if EBIKE_EKF_SPECIALISE
// x86-64: one signed 64 x 64 -> 128-bit multiply, no branch on the signs (wide.hpp; the same
// value).
[[gnu::noinline]] Wide mul(Wide a, Wide b) noexcept {
  return ebike::fixed::detail::mul_shift_signed<kStateFrac>(a, b);
}
#else
[[gnu::noinline]] Wide mul(Wide a, Wide b) noexcept { return mul_shift_inline(a, b, kStateFrac); }
#endif

namespace {
// A product rounded at a constant shift (mul for kStateFrac, else detail::mul_shift). On x86-64
// inlined as wide.hpp's signed kernel: one 64 x 64 -> 128-bit multiply, no branch on the signs
// or the zero test, the same value (tests/fixed/wide_signed_product_test.cpp). Used in the
// angle conversions and the phase slope, where it paid; in place of mul in model_step(),
// build_transition() or implicit_transition() it was slower (docs/cvt-estimator.md). The calls
// of before on the budgeted targets (code size).
template <int kShift>
#if EBIKE_EKF_SPECIALISE
[[gnu::always_inline]] inline Wide mul_shift_k(Wide a, Wide b) noexcept {
  return ebike::fixed::detail::mul_shift_signed<kShift>(a, b);
}
#else
Wide mul_shift_k(Wide a, Wide b) noexcept {
  if constexpr (kShift == kStateFrac) return mul(a, b);  // the code of before: no shift argument
  return detail::mul_shift(a, b, kShift);
}
#endif
// mul inlined on x86-64 (zoh_transition()).
[[gnu::always_inline]] inline Wide mulp(Wide a, Wide b) noexcept {
  return mul_shift_k<kStateFrac>(a, b);
}
}  // namespace

namespace {

// Rows 2, 3 of T~ first: the implicit schemes' rows 0, 1 are formed from them (fb_).
// q = 0..3 gives 2, 3, 0, 1.
constexpr std::size_t row_order(std::size_t q) noexcept { return (q + 2) & 3U; }

// ---------------------------------------------------------------------------------------------
// 64 x 32-bit products (the covariance work; docs/cvt-estimator.md "Products")
//
// Every covariance product has one factor that is a derived multiplier (an entry of hA, a
// measurement coefficient, a gain) and one int64 covariance word. The multiplier is carried as
// a 32-bit mantissa and a shift, so the exact product needs two 32 x 32 -> 64-bit products
// instead of the four (plus carries) of a 64 x 64 -> 128-bit one.

// round(a m / 2^shift), m < 2^32 unsigned, 0 <= shift <= 64; a in [-kMax, kMax]; saturated.
// a = ah 2^32 + al, ah = a >> 32 in [-2^31, 2^31), al in [0, 2^32): the product is
// (ah m + (al m >> 32)) 2^32 + (al m mod 2^32) exactly, with |ah m| <= 2^31 (2^32 - 1) < 2^63,
// al m < 2^64 (unsigned), and hi = ah m + (al m >> 32) in [-2^63 + 2^31, 2^63 - 2^31 - 1].
// For shift > 32, floor((hi 2^32 + l + 2^(shift-1)) / 2^shift) = (hi + 2^(shift-33)) >>
// (shift - 32) because 0 <= l < 2^32 (the low word never carries into the rounded result),
// and hi + 2^31 cannot overflow.
EBIKE_EKF_INLINE Wide mul_u32(Wide a, std::uint32_t m, int shift) noexcept {
  const Wide ah = a >> 32;
  const std::uint64_t lo = (static_cast<std::uint64_t>(a) & 0xFFFFFFFFULL) * m;
  const Wide hi = ah * static_cast<Wide>(m) + static_cast<Wide>(lo >> 32);
  if (shift > 32) {
    const int k = shift - 32;
    return (hi + (Wide{1} << (k - 1))) >> k;
  }
  const std::uint64_t l32 = lo & 0xFFFFFFFFULL;
  if (shift == 32) return hi + static_cast<Wide>((l32 + 0x80000000ULL) >> 32);
  const int k = 32 - shift;  // result = hi 2^k + round(l32 / 2^shift): may saturate
  const Wide lim = kMax >> k;
  if (hi > lim) return kMax;
  if (hi < -lim) return -kMax;
  const Wide frac = shift == 0
                        ? static_cast<Wide>(l32)
                        : static_cast<Wide>((l32 + (std::uint64_t{1} << (shift - 1))) >> shift);
  return add(hi * (Wide{1} << k), frac);
}

// The same with a signed multiplier |m| < 2^31: al m is then a signed product of magnitude
// < 2^63 and hi = ah m + (al m >> 32) (arithmetic shift) lies within +-(2^62 + 2^31).
EBIKE_EKF_INLINE Wide mul_s32(Wide a, std::int32_t m, int shift) noexcept {
  const Wide ah = a >> 32;
  const Wide lo = static_cast<Wide>(static_cast<std::uint64_t>(a) & 0xFFFFFFFFULL) * m;
  const Wide hi = ah * m + (lo >> 32);
  if (shift > 32) {
    const int k = shift - 32;
    return (hi + (Wide{1} << (k - 1))) >> k;
  }
  const auto l32 = static_cast<std::uint64_t>(lo) & 0xFFFFFFFFULL;
  if (shift == 32) return hi + static_cast<Wide>((l32 + 0x80000000ULL) >> 32);
  const int k = 32 - shift;
  const Wide lim = kMax >> k;
  if (hi > lim) return kMax;
  if (hi < -lim) return -kMax;
  const Wide frac = shift == 0
                        ? static_cast<Wide>(l32)
                        : static_cast<Wide>((l32 + (std::uint64_t{1} << (shift - 1))) >> shift);
  return add(hi * (Wide{1} << k), frac);
}

// mul_s32 as a call, for the rare paths (code size on the 64-bit targets, where mul_s32 is
// inlined).
[[gnu::noinline]] Wide mul_s32_call(Wide a, std::int32_t m, int shift) noexcept {
  return mul_s32(a, m, shift);
}

// acc + a f, saturating, as a call: the implicit schemes' beta' products of
// propagate_covariance() (code size on every budgeted target).
[[gnu::noinline]] Wide add_product(Wide acc, Wide a, const detail::FEntry& f) noexcept {
  return add(acc, mul_s32_call(a, f.m, f.shift));
}

// mul_u32 for any shift (a state increment's shift depends on the data): outside [0, 64] the
// exact 128-bit path.
[[gnu::noinline]] Wide mul_u32_any(Wide a, std::uint32_t m, int shift) noexcept {
  if (shift >= 0 && shift <= 64) return mul_u32(a, m, shift);
  return mul_shift_inline(a, static_cast<Wide>(m), shift);
}

// a negated when mask = -1 (a in [-kMax, kMax], so -a is representable).
Wide negate_if(Wide a, Wide mask) noexcept { return (a ^ mask) - mask; }

ebike::fixed::detail::U128 mag128(Wide a, Wide b) noexcept {
  return ebike::fixed::detail::mul_wide(
      a < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(a) : static_cast<std::uint64_t>(a),
      b < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(b) : static_cast<std::uint64_t>(b));
}

// p 2^-base as mant 2^-shift with mant < 2^bits (bits = 31 or 32): rounded to nearest, so the
// relative error is <= 2^-bits once mant is normalised to [2^(bits-1), 2^bits); shift is kept
// in [0, 64] (the kernels' range): a value below 2^-64 keeps fewer bits (its absolute error
// stays <= 2^-65), one of 2^bits or more saturates.
struct Mant {
  std::uint32_t mag;
  int shift;
};
// Out of line on the budgeted targets (code size); inlined on x86-64, where the calls and the
// generic bit count were 8 % of an implicit step (perf).
#if EBIKE_EKF_SPECIALISE
#define EBIKE_EKF_ENTRY_INLINE [[gnu::always_inline]] inline
#else
#define EBIKE_EKF_ENTRY_INLINE [[gnu::noinline, gnu::noclone]]
#endif
EBIKE_EKF_ENTRY_INLINE Mant normalise(ebike::fixed::detail::U128 p, int base, int bits) noexcept {
  const int b = p.hi != 0 ? 128 - std::countl_zero(p.hi) : 64 - std::countl_zero(p.lo);
  int drop = b > bits ? b - bits : 0;
  int shift = base - drop;
  if (shift > 64) {
    drop += shift - 64;
    shift = 64;
  }
  const std::uint64_t sat = (std::uint64_t{1} << bits) - 1;
  if (shift < 0) return {static_cast<std::uint32_t>(sat), 0};
  std::uint64_t m = drop == 0 ? p.lo : ebike::fixed::detail::shr_round(p, drop);  // < 2^33
  if (m > sat) {  // rounding carried into bit `bits`: m = 2^bits, halving is exact
    m >>= 1;
    if (--shift < 0) return {static_cast<std::uint32_t>(sat), 0};
  }
  return {static_cast<std::uint32_t>(m), shift};
}

// An entry of F~ - I: x 2^-32 c 2^-frac (x in Q31.32, c an exact multiplier: A h, beta W, ...)
// scaled by 2^(c_i - c_k), as a signed 31-bit mantissa (relative error <= 2^-31).
EBIKE_EKF_ENTRY_INLINE detail::FEntry f_entry(std::size_t i, std::size_t k, Wide x, Wide c,
                                              int frac) noexcept {
  detail::FEntry e{};
  const Mant m = normalise(mag128(x, c), 32 + frac - (kCovScale[i] - kCovScale[k]), 31);
  e.m = x < 0 ? -static_cast<std::int32_t>(m.mag) : static_cast<std::int32_t>(m.mag);
  e.shift = m.shift;
  e.col = static_cast<std::uint32_t>(k);
  return e;
}

}  // namespace

namespace detail {

Wide mul_shift(Wide a, Wide b, int shift) noexcept { return mul_shift_inline(a, b, shift); }

Wide counts_to_rad(Wide counts) noexcept { return mul_shift_k<60>(counts, kTwoPiQ60); }

BinaryAngle rad_to_angle(Wide rad) noexcept {
  // counts = rad / (2 pi) with rad in Q31.32; the low 32 bits are the angle modulo one turn
  // (two's complement makes this right for negative angles too).
  const Wide counts = mul_shift_k<63>(rad, kInvTwoPiQ63);
  return BinaryAngle::from_raw(static_cast<std::uint32_t>(static_cast<std::uint64_t>(counts)));
}

Wide wrap_pi(Wide rad) noexcept {
  if (rad >= -kPi && rad <= kPi) return rad;
  const Wide counts = mul_shift_k<63>(rad, kInvTwoPiQ63);
  const Wide turns = (counts + (Wide{1} << 31)) >> 32;  // nearest whole turn (|turns| < 2^29)
  return sub(rad, counts_to_rad(turns * (Wide{1} << 32)));
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Filter

Ekf::Ekf(const EkfConstants& constants) noexcept : k_(constants) {
#if EBIKE_FIXED_EKF_SIMD
  simd_ = detail::simd_supported();  // once: the CPU's feature bits (ekf_simd.hpp)
#endif
  build_rows();
  reset();
}

[[gnu::cold]] [[gnu::noinline]] void Ekf::build_rows() noexcept {
  // The measurement rows h (sec. 3.1) as 32-bit multipliers of the scaled covariance:
  // u~_i = sum h_k P~_i,col_k 2^(c_y - c_col), h_k in Q31.32.
  const std::array<std::array<Wide, 2>, kEkfMeasurements> coef{
      {{k_.gs, k_.gc}, {k_.inv_kms, 0}, {k_.inv_kms, 0}, {kOne, 0}, {kOne, 0}}};
  const std::array<std::array<std::size_t, 2>, kEkfMeasurements> col{{{kThetaSun, kThetaCarrier},
                                                                      {kThetaSun, kThetaSun},
                                                                      {kOmegaSun, kOmegaSun},
                                                                      {kTorqueMg1, kTorqueMg1},
                                                                      {kTorqueMg2, kTorqueMg2}}};
  for (std::size_t y = 0; y < kEkfMeasurements; ++y)
    for (std::size_t e = 0; e < 2; ++e) {
      const Wide c = coef[y][e];
      const Mant m = normalise({0, static_cast<std::uint64_t>(abs_w(c))},
                               kStateFrac - (kChannelScale[y] - kCovScale[col[y][e]]), 32);
      hm_[y][e] =
          detail::HEntry{m.mag, c < 0 ? -1 : 0, m.shift, static_cast<std::uint32_t>(col[y][e])};
    }
}

void Ekf::reset() noexcept {
  x_ = EkfVector{};
  p_ = EkfMatrix{};
  nis_ = {};
  rejects_ = {};
  crank_started_ = false;
  mg1_started_ = false;
  crank_counts_ = 0;
  mg1_counts_ = 0;
  latched_ = 0;
  steps_since_init_ = 0;
  half_turn_sum_ = 0;
  half_turn_travel_ = 0;
  half_turn_mean_nm_ = 0;
  below_exit_time_s_ = 0;
  rebases_ = 0;
  initialised_ = false;
  mode_ = EstimatorMode::kStandstill;
}

Wide Ekf::crank_angle() const noexcept {
  return add(mul(k_.gs, x_[kThetaSun]), mul(k_.gc, x_[kThetaCarrier]));
}

Wide Ekf::cyclist_torque() const noexcept {
  const BinaryAngle a = detail::rad_to_angle(crank_angle());
  const BinaryAngle c = a + a + detail::rad_to_angle(x_[kCycPhase]);
  const Wide shape = (sin_q32(c) + kOne) / 2;  // 0.5 sin + 0.5, exact (low bits are zero)
  return add(x_[kCycOffset], mul(x_[kCycMax], shape));
}

void Ekf::pin(std::size_t i, Wide value) noexcept {
  x_[i] = value;
  pinned_[i] = true;
  active_[i] = false;
  for (std::size_t j = 0; j < kEkfStates; ++j) {
    p_[i][j] = 0;
    p_[j][i] = 0;
  }
}

[[gnu::cold]] void Ekf::set_mode(EstimatorMode mode) noexcept {
  const auto release = [this](std::size_t i) {
    if (pinned_[i]) {
      pinned_[i] = false;
      p_[i][i] = k_.initial_variance[i];
    }
    active_[i] = true;
  };
  mode_ = mode;
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    if (!pinned_[i]) active_[i] = true;
  }
  if (mode == EstimatorMode::kSine) {
    release(kCycMax);
    release(kCycPhase);
  } else {
    if (!pinned_[kCycMax] || !pinned_[kCycPhase]) fold_sine_into_offset();
    pin(kCycMax, 0);
    pin(kCycPhase, k_.phase_default_rad);
  }
  active_[kGradient] = mode != EstimatorMode::kStandstill;
  if (!k_.mg2_fitted) pin(kTorqueMg2, 0);
  // The unpinned states in index order: pinned rows and columns of P are zero, so the
  // covariance loops run over these only (and the upper triangle stays upper).
  n_live_ = 0;
  for (std::size_t i = 0; i < kEkfStates; ++i)
    if (!pinned_[i]) live_[n_live_++] = static_cast<std::uint8_t>(i);
#if EBIKE_FIXED_EKF_SIMD
  live_mask_ = 0;
  active_mask_ = 0;
  for (std::size_t ii = 0; ii < n_live_; ++ii) {
    live_mask_ |= 1U << live_[ii];
    if (active_[live_[ii]]) active_mask_ |= 1U << live_[ii];
  }
#endif
}

// T_off' = T_cyc(x), P' = J P J^T with row 4 of J = g (float twin). In the scaled domain
// row~_j = sum_k g_k 2^(c_4 - c_k) P~_kj and P~'_44 = sum_k g_k 2^(c_4 - c_k) row~_k.
// Mode switches, the first sample and re-basing are rare: [[gnu::cold]] (optimised for size).
[[gnu::cold]] void Ekf::fold_sine_into_offset() noexcept {
  const BinaryAngle a = detail::rad_to_angle(crank_angle());
  const BinaryAngle c = a + a + detail::rad_to_angle(x_[kCycPhase]);
  const Wide sin_c = sin_q32(c), cos_c = cos_q32(c);
  const Wide dt_dcrank = mul(x_[kCycMax], cos_c);
  EkfVector& g = u_;  // scratch (never nested in update_scalar)
  g.fill(0);
  g[kThetaSun] = mul(dt_dcrank, k_.gs);
  g[kThetaCarrier] = mul(dt_dcrank, k_.gc);
  g[kCycOffset] = kOne;
  g[kCycMax] = (sin_c + kOne) / 2;
  g[kCycPhase] = detail::mul_shift(x_[kCycMax], cos_c, kStateFrac + 1);
  x_[kCycOffset] = cyclist_torque();
  const int c4 = kCovScale[kCycOffset];
  EkfVector& row = kg_;
  row.fill(0);
  for (std::size_t j = 0; j < kEkfStates; ++j)
    for (std::size_t k = 0; k < kEkfStates; ++k)
      if (g[k] != 0)
        row[j] = add(row[j], detail::mul_shift(g[k], p_[k][j], kStateFrac - (c4 - kCovScale[k])));
  Wide diag = 0;
  for (std::size_t k = 0; k < kEkfStates; ++k)
    if (g[k] != 0)
      diag = add(diag, detail::mul_shift(g[k], row[k], kStateFrac - (c4 - kCovScale[k])));
  for (std::size_t j = 0; j < kEkfStates; ++j) {
    p_[kCycOffset][j] = row[j];
    p_[j][kCycOffset] = row[j];
  }
  p_[kCycOffset][kCycOffset] = diag;
}

void Ekf::update_modes(Wide h) noexcept {
  const Wide v = abs_w(mul(x_[kOmegaCarrier], k_.wheel_radius_m));
  const Wide torque_nm = cyclist_torque();
  // make_estimate() reuses it unless the state changes before (a mode switch's fold below, a
  // clamp or the phase wrap in condition()): one sine fewer per step.
  torque_cache_ = torque_nm;
  torque_cached_ = true;
  const Wide crank_speed = add(mul(k_.gs, x_[kOmegaSun]), mul(k_.gc, x_[kOmegaCarrier]));
  const Wide travel = mul(abs_w(crank_speed), h);
  half_turn_sum_ = add(half_turn_sum_, mul(torque_nm, travel));
  half_turn_travel_ = add(half_turn_travel_, travel);
  if (half_turn_travel_ >= kPi) {
    half_turn_mean_nm_ = div_q(half_turn_sum_, half_turn_travel_, kStateFrac);
    half_turn_sum_ = 0;
    half_turn_travel_ = 0;
  }
  below_exit_time_s_ = torque_nm < k_.sine_exit_nm ? add(below_exit_time_s_, h) : 0;
  EstimatorMode next = mode_;
  if (v < k_.v_min_mps) {
    next = EstimatorMode::kStandstill;
  } else if (mode_ == EstimatorMode::kSine) {
    if (half_turn_mean_nm_ < k_.sine_exit_nm || below_exit_time_s_ >= k_.sine_exit_max_s)
      next = EstimatorMode::kConstantTorque;
  } else if (half_turn_mean_nm_ > k_.sine_enter_nm) {
    next = EstimatorMode::kSine;
  } else {
    next = EstimatorMode::kConstantTorque;
  }
  if (next != mode_) {
    if (next != EstimatorMode::kSine && torque_nm < half_turn_mean_nm_)
      half_turn_mean_nm_ = torque_nm;
    half_turn_sum_ = 0;
    half_turn_travel_ = 0;
    below_exit_time_s_ = 0;
    torque_cached_ = false;
    set_mode(next);
  }
}

[[gnu::cold]] void Ekf::initialise(Wide crank_rad, Wide mg1_rad, const Measurement& m,
                                   bool mg2_ok) noexcept {
  x_ = EkfVector{};
  x_[kThetaSun] = mul(mg1_rad, k_.k_ms);
  x_[kThetaCarrier] =
      add(mul(k_.carrier_from_crank, crank_rad), mul(k_.carrier_from_sun, x_[kThetaSun]));
  x_[kOmegaSun] =
      clamp_abs(mul(Wide{m.mg1_speed_rad_s.raw()} << 13, k_.k_ms), k_.state_limit[kOmegaSun]);
  x_[kTorqueMg1] = clamp_abs(Wide{m.mg1_torque_nm.raw()} << 9, k_.state_limit[kTorqueMg1]);
  if (k_.mg2_fitted && m.mg2_valid && mg2_ok)
    x_[kTorqueMg2] = clamp_abs(Wide{m.mg2_torque_nm.raw()} << 9, k_.state_limit[kTorqueMg2]);
  x_[kCycOffset] = clamp_abs(mul(x_[kTorqueMg1], k_.offset_from_mg1), k_.state_limit[kCycOffset]);
  x_[kCycPhase] = k_.phase_default_rad;
  p_ = EkfMatrix{};
  for (std::size_t i = 0; i < kEkfStates; ++i) p_[i][i] = k_.initial_variance[i];
  pinned_ = {};
  active_.fill(true);
  nis_ = {};
  rejects_ = {};
  mode_ = EstimatorMode::kStandstill;
  set_mode(EstimatorMode::kStandstill);
  initialised_ = true;
  steps_since_init_ = 0;
}

// The hA~ rows of predict() from dT_cyc/dx (in z_) and the load slopes (own frame: the M0+
// stack budget).
[[gnu::noinline]] void Ekf::build_transition(Wide h, Wide dload_dw, Wide dload_da) noexcept {
  const EkfVector& dtcyc = z_;
  // Rows 2, 3 of A in Q31.32 (t_ is scratch until propagate_covariance()).
  EkfVector& a2 = t_[0];
  EkfVector& a3 = t_[1];
  for (std::size_t r = 0; r < 2; ++r) {
    EkfVector& a = r == 0 ? a2 : a3;
    const Wide ar = r == 0 ? k_.a_sun_tcyc : k_.a_carrier_tcyc;
    const Wide i_rc = r == 0 ? k_.i12 : k_.i22;  // M^-1[r][carrier]
    for (std::size_t j = 0; j < kEkfStates; ++j) {
      Wide a_rj = dtcyc[j] != 0 ? mul(ar, dtcyc[j]) : 0;
      if (j == kTorqueMg1) a_rj = r == 0 ? k_.a_sun_mg1 : k_.a_carrier_mg1;
      if (j == kTorqueMg2) a_rj = i_rc;
      if (j == kOmegaCarrier) a_rj = -mul(i_rc, dload_dw);
      if (j == kGradient) a_rj = -mul(i_rc, dload_da);
      a[j] = a_rj;  // A[:, w_sun] = 0: nothing in the model depends on w_sun
    }
  }
  if (k_.scheme == Discretisation::kExplicitEuler) {
    // F - I = hA: each entry (hA)_ik 2^(c_i - c_k) from the exact product A_ik h (Q31.32 x
    // Q31.32 = 2^-64), normalised to a signed 31-bit mantissa.
    fe_[0][0] = f_entry(0, kOmegaSun, kOne, h, kStateFrac);
    fe_[1][0] = f_entry(1, kOmegaCarrier, kOne, h, kStateFrac);
    fn_[0] = 1;
    fn_[1] = 1;
    for (std::size_t r = 2; r < 4; ++r) {
      std::uint32_t n = 0;
      for (std::size_t j = 0; j < kEkfStates; ++j) {
        const Wide a_rj = (r == 2 ? a2 : a3)[j];
        if (pinned_[j] || a_rj == 0) continue;  // zero P rows, or a zero entry of A
        fe_[r][n++] = f_entry(r, j, a_rj, h, kStateFrac);
      }
      fn_[r] = n;
    }
    // x+ = x + h f(x).
    for (std::size_t i = 0; i < 4; ++i) x_[i] = add(x_[i], mul(h, fx_[i]));
  }
  // The implicit schemes continue in implicit_transition(), a sibling frame (predict()).
}

// Implicit Euler (sec. 3.2.4, beta = h) and Tustin (sec. 3.2.5, beta = h / 2) on the block form
// (float inverse_i_minus): Am = [[0, I], [P, R]] with P = A[2:4, 0:2], R = A[2:4, 2:4],
// N = (I - beta Am)^-1 = [[I + beta^2 W P, beta W], [beta W P, W]], W = (I - M)^-1,
// M = beta R + beta^2 P. Phi = N (implicit Euler) or 2N - I (Tustin), Psi = h N[:, 2:4] S with
// S = A[2:4, 4:10], Gamma = h N. N - I is formed without the cancellation of 1 - 1: W - I = W M,
// and 1 / det = 1 + (1 - det) / det. All in Q31.32 (2^-33 per operation, as the first version's
// F); each entry of Phi - I and Psi then becomes a 31-bit mantissa.
EBIKE_EKF_IMPLICIT_COLD [[gnu::noinline]] void Ekf::implicit_transition(Wide h) noexcept {
  const EkfVector& a2 = t_[0];
  const EkfVector& a3 = t_[1];
  const bool tustin = k_.scheme != Discretisation::kImplicitEuler;  // kZoh without the ZOH build
  // beta v, one product at a time: beta^2 in Q31.32 would keep 12 bits (1e-6 = 4295 LSB), and
  // h / 2 would truncate an odd h; (h v) / 2 is rounded instead (half up, no overflow).
  const auto bm = [h, tustin](Wide v) {
    const Wide p = mul(h, v);
    return tustin ? (p >> 1) + (p & 1) : p;
  };
  const Wide m00 = bm(bm(a2[0])), m01 = add(bm(a2[3]), bm(bm(a2[1])));
  const Wide m10 = bm(bm(a3[0])), m11 = add(bm(a3[3]), bm(bm(a3[1])));
  // det = (1 - m00)(1 - m11) - m01 m10 = 1 - g, g = m00 + m11 - m00 m11 + m01 m10.
  const Wide g = sub(add(m00, m11), sub(mul(m00, m11), mul(m01, m10)));
  const Wide det = sub(kOne, g);
  const Wide inv_det = add(kOne, g >= 0 ? div_q(g, det, kStateFrac) : -div_q(-g, det, kStateFrac));
  std::array<std::array<Wide, 2>, 2>& w = w_;  // W (member scratch: the M0+ stack budget)
  w[0][0] = mul(inv_det, sub(kOne, m11));
  w[0][1] = mul(inv_det, m01);
  w[1][0] = mul(inv_det, m10);
  w[1][1] = mul(inv_det, sub(kOne, m00));
  // N - I (4 x 4), with W P and W M kept for the covariance entries.
  std::array<std::array<Wide, 4>, 4>& n = n_;
  std::array<std::array<Wide, 2>, 2>& wp = wp_;
  std::array<std::array<Wide, 2>, 2>& wm = wm_;
  for (std::size_t r = 0; r < 2; ++r)
    for (std::size_t c = 0; c < 2; ++c) {
      wp[r][c] = add(mul(w[r][0], a2[c]), mul(w[r][1], a3[c]));
      wm[r][c] = add(mul(w[r][0], c == 0 ? m00 : m01), mul(w[r][1], c == 0 ? m10 : m11));
      n[r][c] = bm(bm(wp[r][c]));  // beta^2 W P
      n[r][2 + c] = bm(w[r][c]);   // beta W
      n[2 + r][c] = bm(wp[r][c]);  // beta W P
      n[2 + r][2 + c] = wm[r][c];  // W - I = W M
    }
  // x+ = x + h N f = x + h f + h (N - I) f.
  std::array<Wide, 4>& dx = dx_;
  for (std::size_t i = 0; i < 4; ++i) {
    Wide acc = fx_[i];
    for (std::size_t k = 0; k < 4; ++k) acc = add(acc, mul(n[i][k], fx_[k]));
    dx[i] = mul(h, acc);
  }
  // The covariance entries of Phi - I and Psi, each from one exact product of a Q31.32 factor
  // (W P, W M, W S: all of order one or their natural size) with the exact beta = h 2^-bf or
  // h, then a 31-bit mantissa: relative 2^-31 as for explicit Euler, where forming beta W P in
  // Q31.32 first would lose bits on the small entries (the first version formed beta^2 W P so,
  // and the phase drifted to 1.03x its tolerance over the hour). Tustin's Phi - I = 2 (N - I):
  // one fraction bit less. Rows 0, 1 are beta times rows 2, 3 (below).
  const auto h_mag = static_cast<Wide>(h);  // step() keeps h in (0, dt_max]
  const int bf = tustin ? 33 : 32;
  const int tw = tustin ? 1 : 0;
  // Rows 0, 1 (top) of F - I are beta times rows 2, 3 plus gamma on the speed: beta^2 W P =
  // beta (beta W P), beta W = beta (W M) + beta I, h beta W S = beta (h W S); Tustin doubles
  // Phi - I but not Psi, so gamma = beta (1 + tw). propagate_covariance() then forms T~ rows
  // 0, 1 from rows 2, 3: one or two products per column instead of up to ten
  // (docs/cvt-estimator.md "Native 128-bit kernels and fast paths").
  // With beta' = beta 2^(c_r - c_(r+2)): T~_r = P~_r + beta' (T~_(r+2) - P~_(r+2)) + gamma'
  // P~_(r+2) = P~_r + beta' T~_(r+2) + (gamma' - beta') P~_(r+2), and gamma' - beta' is 0
  // (implicit Euler) or beta' (Tustin): one entry or none, plus beta' times row r + 2 of T~.
  for (std::size_t r = 0; r < 2; ++r) {
    fb_[r] = f_entry(r, 2 + r, kOne, h_mag, bf);  // beta'
    fe_[r][0] = fb_[r];
    fn_[r] = tustin ? 1 : 0;
  }
  for (std::size_t i = 2; i < 4; ++i) {  // rows 2, 3 (bottom)
    const std::size_t r = i & 1U;        // the row of W
    std::uint32_t cnt = 0;
    for (std::size_t k = 0; k < kEkfStates; ++k) {
      if (pinned_[k]) continue;
      Wide x = 0, c = h_mag;
      int frac = 32;
      if (k < 2) {  // beta W P
        x = wp[r][k];
        frac = bf - tw;
      } else if (k < 4) {  // W M
        x = wm[r][k - 2];
        c = 1;
        frac = -tw;
      } else {  // Psi = h W S
        x = add(mul(w[r][0], a2[k]), mul(w[r][1], a3[k]));
      }
      if (x != 0) fe_[i][cnt++] = f_entry(i, k, x, c, frac);
    }
    fn_[i] = cnt;
  }
  for (std::size_t i = 0; i < 4; ++i) x_[i] = add(x_[i], dx[i]);
}

// ---------------------------------------------------------------------------------------------
// Exact ZOH (sec. 3.2.2) in Q15.48. Derivation and bounds: docs/cvt-estimator.md "The exact ZOH
// in fixed point". Built only with EBIKE_FIXED_CVT_ZOH (ebike/fixed/cvt/ekf.hpp: the codegen
// size budgets), so nothing here is size-bound: it is written for speed.
#if EBIKE_FIXED_CVT_ZOH
namespace {

// The balanced path's matrices: Q2.61 (range +-4; every value there is below 2 in magnitude).
constexpr int kZohWork = 61;
constexpr Wide kZohWorkHalf = Wide{1} << (kZohWork - 1);  // 1/2
// The balancing shift b <= 12, so that every output shift 61 - 48 -+ b stays >= 1.
constexpr int kZohMaxBalance = kZohWork - kZohFrac - 1;
// The Taylor tail of phi1 is kept below 2^-kZohTail (the order is chosen per step from the norm);
// order 14 reaches it at ||Y|| = 1/2, the path's limit (kZohOrderLimit's static_assert).
constexpr int kZohTail = 58;
constexpr int kZohMaxOrder = 14;

// round(2^61 / (k + 1)!), k = 0..kZohMaxOrder: the coefficients of phi1(Y) = sum Y^k / (k + 1)!
// (15! < 2^41: exact integers; each coefficient within 2^-62).
constexpr std::array<Wide, kZohMaxOrder + 1> kZohCoeff = [] {
  std::array<Wide, kZohMaxOrder + 1> c{};
  Wide f = 1;
  for (std::size_t k = 0; k < c.size(); ++k) {
    f *= static_cast<Wide>(k + 1);
    c[k] = ((Wide{1} << kZohWork) + f / 2) / f;
  }
  return c;
}();

// Whether the tail of phi1 after the Y^m / (m + 1)! term is provably below 2^-kZohTail for
// ||Y||_inf = nu 2^-61 (nu <= 2^60): the tail is at most t = nu^(m+1) / (m+2)! / (1 - nu / (m+3))
// <= (6/5) nu^(m+1) / (m+2)!. The term is carried as mant 2^-(61+e) and every operation rounds
// it up (the + 1s), so the test is conservative; integers only (the header's rule).
constexpr bool zoh_tail_below(std::uint64_t nu, int m) noexcept {
  std::uint64_t t = std::uint64_t{1} << 61;  // the k = 0 term, 1 / 1!
  int e = 0;
  for (int k = 1; k <= m + 1; ++k) {
    const ebike::fixed::detail::U128 p = ebike::fixed::detail::mul_wide(t, nu);  // < 2^122
    const std::uint64_t q = ((p.hi << 3) | (p.lo >> 61)) + 1;                    // >= p / 2^61
    t = q / static_cast<std::uint64_t>(k + 1) + 1;                               // >= q / (k+1)
    while (t < (std::uint64_t{1} << 60)) {  // keep 60 significant bits
      t <<= 1;
      ++e;
    }
  }
  // (6/5) t 2^-(61+e) <= 2^-kZohTail  <=>  6 t <= 5 2^d, d = 61 + e - kZohTail; t < 2^61.
  const int d = 61 + e - kZohTail;
  if (d < 0) return false;
  if (d >= 62) return true;
  return 6 * t <= (std::uint64_t{5} << d);
}

// The largest norm (Q2.61) for which order m meets the tail bound, by bisection at compile
// time; the run time picks the least m whose threshold covers the norm. Each threshold is
// itself checked (zoh_tail_below is an upper bound), and the true tail grows with the norm, so
// every norm below a threshold is covered; 0 marks an order that covers no norm (the norm is
// never 0: delta = h 2^b > 0).
constexpr std::array<std::uint64_t, kZohMaxOrder + 1> kZohOrderLimit = [] {
  std::array<std::uint64_t, kZohMaxOrder + 1> lim{};
  for (int m = 0; m <= kZohMaxOrder; ++m) {
    std::uint64_t lo = 0, hi = std::uint64_t{1} << 60;
    if (zoh_tail_below(hi, m)) {
      lim[static_cast<std::size_t>(m)] = hi;
      continue;
    }
    while (hi - lo > 1) {
      const std::uint64_t mid = lo + (hi - lo) / 2;
      (zoh_tail_below(mid, m) ? lo : hi) = mid;
    }
    lim[static_cast<std::size_t>(m)] = lo;
  }
  return lim;
}();
static_assert(kZohOrderLimit[kZohMaxOrder] == std::uint64_t{1} << 60,
              "the largest order covers every norm of the balanced path");

// Exact sum of two to four signed 64 x 64-bit products, rounded once: floor((sum + 2^60) /
// 2^61). The callers keep |sum| < 2^124 and the result below 2^62 (docs: the values of the
// balanced path are below 2). Native 128-bit where the compiler has it, 32-bit limbs elsewhere
// (the same bits).
#if EBIKE_FIXED_NATIVE_WIDE
__extension__ using ZohI128 = __int128;
struct ZohAcc {
  ZohI128 v = 0;
  [[gnu::always_inline]] void add(Wide a, Wide b) noexcept { v += static_cast<ZohI128>(a) * b; }
  [[gnu::always_inline]] Wide round() const noexcept {
    return static_cast<Wide>((v + (ZohI128{1} << (kZohWork - 1))) >> kZohWork);
  }
};
#else
struct ZohAcc {
  std::uint64_t hi = 0, lo = 0;  // two's complement
  void add(Wide a, Wide b) noexcept {
    const auto mag = [](Wide v) {
      return v < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(v)
                   : static_cast<std::uint64_t>(v);
    };
    ebike::fixed::detail::U128 p = ebike::fixed::detail::mul_wide(mag(a), mag(b));
    if ((a < 0) != (b < 0)) {
      p.lo = ~p.lo + 1;
      p.hi = ~p.hi + (p.lo == 0 ? 1U : 0U);
    }
    const std::uint64_t l = lo + p.lo;
    hi += p.hi + (l < lo ? 1U : 0U);
    lo = l;
  }
  Wide round() const noexcept {
    const std::uint64_t l = lo + (std::uint64_t{1} << (kZohWork - 1));
    const std::uint64_t h = hi + (l < lo ? 1U : 0U);
    return static_cast<Wide>((l >> kZohWork) | (h << (64 - kZohWork)));
  }
};
#endif

// One product of the balanced path, rounded: round(a b / 2^61).
[[gnu::always_inline]] inline Wide zoh_prod(Wide a, Wide b) noexcept {
  ZohAcc s;
  s.add(a, b);
  return s.round();
}

// round(v / 2^r), r >= 1 (half up): the balanced Q2.61 words to Q15.48.
[[gnu::always_inline]] inline Wide zoh_out(Wide v, int r) noexcept {
  return (v + (Wide{1} << (r - 1))) >> r;
}

// out = c I + Y G (c = 0: Y G) on the structure of Y = [[0, delta I], [Y_2; Y_3]]: rows 0, 1
// are delta times rows 2, 3 of G (one product each), rows 2, 3 are dot products over the
// columns of Y_2, Y_3 (column 2, omega_sun, is zero in this model: kSkip2 drops it).
template <bool kSkip2>
[[gnu::always_inline]] inline void zoh_step(const detail::Mat4& y, Wide delta,
                                            const detail::Mat4& g, Wide c,
                                            detail::Mat4& out) noexcept {
  for (std::size_t r = 0; r < 2; ++r)
    for (std::size_t j = 0; j < 4; ++j) out[r][j] = zoh_prod(delta, g[r + 2][j]) + (r == j ? c : 0);
  for (std::size_t r = 2; r < 4; ++r)
    for (std::size_t j = 0; j < 4; ++j) {
      ZohAcc s;
      s.add(y[r][0], g[0][j]);
      s.add(y[r][1], g[1][j]);
      if constexpr (!kSkip2) s.add(y[r][2], g[2][j]);
      s.add(y[r][3], g[3][j]);
      out[r][j] = s.round() + (r == j ? c : 0);
    }
}

// Horner on phi1 to order m, then e^Y - I = Y phi1(Y): m + 1 structured products (G and t
// alternate, no copies; phi1 ends in g).
template <bool kSkip2>
void zoh_horner(const detail::Mat4& y, Wide delta, int m, detail::Mat4& g, detail::Mat4& t,
                detail::Mat4& e) noexcept {
  detail::Mat4* cur = &g;
  detail::Mat4* next = &t;
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < 4; ++j)
      g[i][j] = i == j ? kZohCoeff[static_cast<std::size_t>(m)] : 0;
  for (int k = m - 1; k >= 0; --k) {  // G = c_k I + Y G
    zoh_step<kSkip2>(y, delta, *cur, kZohCoeff[static_cast<std::size_t>(k)], *next);
    detail::Mat4* const done = next;
    next = cur;
    cur = done;
  }
  zoh_step<kSkip2>(y, delta, *cur, 0, e);
  if (cur != &g) g = *cur;
}

// The scaled path (the first version, unchanged): X = A_m h 2^-s in Q15.48 with ||X||_inf <= 1/2,
// phi1 by Horner to the fixed kZohOrder, then s squarings. Only where balancing cannot bring the
// norm to 1/2 (dt far above 1 ms with a large T_max).
Wide zoh_add(Wide a, Wide b) noexcept {  // saturating to +-(2^63 - 1)
  if (b > 0 && a > kMax - b) return kMax;
  if (b < 0 && a < -kMax - b) return -kMax;
  return a + b;
}
// out = a b with every product rounded by 2^-shift (shift = kZohFrac keeps Q15.48), saturated.
void zoh_mul(const detail::Mat4& a, const detail::Mat4& b, int shift, detail::Mat4& out) noexcept {
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < 4; ++j) {
      Wide acc = 0;
      for (std::size_t l = 0; l < 4; ++l)
        acc = zoh_add(acc, detail::mul_shift(a[i][l], b[l][j], shift));
      out[i][j] = acc;
    }
}
[[gnu::cold]] [[gnu::noinline]] void zoh_exponential_scaled(const EkfVector& a2,
                                                            const EkfVector& a3, Wide h,
                                                            detail::ZohMats& z) noexcept {
  detail::Mat4& e1 = z.e1;
  detail::Mat4& g = z.g;
  detail::Mat4& x = z.x;
  detail::Mat4& t = z.t;
  constexpr Wide kOneZ = Wide{1} << kZohFrac;
  Wide norm = kOne;  // rows 0, 1 of A_m are unit rows
  for (std::size_t r = 0; r < 2; ++r) {
    Wide sum = 0;
    for (std::size_t j = 0; j < 4; ++j) {
      const Wide v = (r == 0 ? a2 : a3)[j];
      sum = zoh_add(sum, v < 0 ? -v : v);
    }
    norm = sum > norm ? sum : norm;
  }
  Wide nh = detail::mul_shift(norm, h, kStateFrac);
  int s = 0;
  while (nh > kOne / 2 && s < 62) {  // halving rounded up: never below the true norm
    nh = (nh + 1) >> 1;
    ++s;
  }
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < 4; ++j) {
      const Wide am = i < 2 ? (j == i + 2 ? kOne : 0) : (i == 2 ? a2 : a3)[j];
      x[i][j] = detail::mul_shift(am, h, 2 * kStateFrac - kZohFrac + s);
      g[i][j] = i == j ? kOneZ : 0;
    }
  for (int k = detail::kZohOrder; k >= 1; --k) {  // G = I + X G / (k + 1)
    zoh_mul(x, g, kZohFrac, t);
    const Wide recip = ((Wide{1} << 62) + (k + 1) / 2) / (k + 1);  // round(2^62 / (k + 1))
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t j = 0; j < 4; ++j)
        g[i][j] = zoh_add(i == j ? kOneZ : 0, detail::mul_shift(t[i][j], recip, 62));
  }
  zoh_mul(x, g, kZohFrac, e1);
  z.balanced = false;
  z.b = 0;
  z.s = s;
  for (int q = 0; q < s; ++q) {
    zoh_mul(e1, g, kZohFrac + 1, t);
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t j = 0; j < 4; ++j) g[i][j] = zoh_add(g[i][j], t[i][j]);
    zoh_mul(e1, e1, kZohFrac, t);
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t j = 0; j < 4; ++j) e1[i][j] = zoh_add(zoh_add(e1[i][j], e1[i][j]), t[i][j]);
  }
}

std::uint64_t zoh_mag(Wide v) noexcept {
  return v < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
}

}  // namespace

namespace detail {
// The balanced path: with D = diag(2^-b, 2^-b, 1, 1), Y = D^-1 X D = [[0, h 2^b I], [P h 2^-b,
// R h]] has the same exponential up to the exact power-of-two scaling e^X = D e^Y D^-1, and for
// the stiff mechanical block (P h ~ 1, h ~ 1e-3) a far smaller norm: ~sqrt(|P| h^2) instead of
// |P| h, so no squaring and a low order. Y in Q2.61, the order from ||Y||_inf, the products
// exact in 128 bits and rounded once per entry.
void zoh_exponential(const EkfVector& a2, const EkfVector& a3, Wide h, ZohMats& z) noexcept {
  Mat4& e1 = z.e1;
  Mat4& g = z.g;
  Mat4& x = z.x;
  Mat4& t = z.t;
  // b from the row sums (Q31.32, capped: only a choice; the norm below is exact): the least b
  // where raising it no longer lowers max(2^b, (|P_r| 2^-b + |R_r|)) (times h both sides).
  std::uint64_t pr[2]{}, rr[2]{};
  for (std::size_t r = 0; r < 2; ++r) {
    const EkfVector& a = r == 0 ? a2 : a3;
    constexpr std::uint64_t kCap = std::uint64_t{1} << 61;
    const auto cap = [](std::uint64_t v) { return v > kCap ? kCap : v; };
    pr[r] = cap(zoh_mag(a[0])) + cap(zoh_mag(a[1]));
    rr[r] = cap(zoh_mag(a[2])) + cap(zoh_mag(a[3]));
  }
  const auto cost = [&pr, &rr](int b) {
    std::uint64_t c = std::uint64_t{1} << (kStateFrac + b);
    for (std::size_t r = 0; r < 2; ++r) {
      const std::uint64_t v = (pr[r] >> b) + rr[r];
      c = v > c ? v : c;
    }
    return c;
  };
  int b = 0;
  std::uint64_t cb = cost(0);
  while (b < kZohMaxBalance) {
    const std::uint64_t cn = cost(b + 1);
    if (cn >= cb) break;
    cb = cn;
    ++b;
  }
  // delta = h 2^b exactly (Q31.32 to Q2.61 is a left shift); the path needs delta <= 1/2.
  if (h <= 0 || h > (kOne / 2) >> b) {
    zoh_exponential_scaled(a2, a3, h, z);
    return;
  }
  const Wide delta = h << (kZohWork - kStateFrac + b);
  std::uint64_t nu = static_cast<std::uint64_t>(delta);
  for (std::size_t r = 0; r < 2; ++r) {
    const EkfVector& a = r == 0 ? a2 : a3;
    std::uint64_t sum = 0;
    for (std::size_t j = 0; j < 4; ++j) {
      // Q31.32 x Q31.32 to Q2.61 (right shift 3), bottom-left also 2^-b: rounded (2^-62).
      const Wide v = mul_shift(a[j], h, 2 * kStateFrac - kZohWork + (j < 2 ? b : 0));
      x[r + 2][j] = v;
      const std::uint64_t m = zoh_mag(v);
      sum += m > (std::uint64_t{1} << 61) ? (std::uint64_t{1} << 61) : m;  // no wrap
    }
    nu = sum > nu ? sum : nu;
  }
  if (nu > static_cast<std::uint64_t>(kZohWorkHalf)) {
    zoh_exponential_scaled(a2, a3, h, z);
    return;
  }
  x[0] = {0, 0, delta, 0};
  x[1] = {0, 0, 0, delta};
  z.balanced = true;
  z.b = b;
  z.s = 0;
  int m = 0;
  while (nu > kZohOrderLimit[static_cast<std::size_t>(m)]) ++m;  // m <= kZohMaxOrder
  Mat4 e{};
  if (x[2][2] == 0 && x[3][2] == 0)
    zoh_horner<true>(x, delta, m, g, t, e);
  else
    zoh_horner<false>(x, delta, m, g, t, e);
  // Back to the state frame and Q15.48: (e^X)_ij = 2^(b (j < 2) - b (i < 2)) (e^Y)_ij.
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < 4; ++j) {
      const int r = kZohWork - kZohFrac + (i < 2 ? b : 0) - (j < 2 ? b : 0);
      e1[i][j] = zoh_out(e[i][j], r);
      g[i][j] = zoh_out(g[i][j], r);
    }
}
}  // namespace detail

// Phi = e^{A_m h}, Gamma_m = h G, Psi = Gamma_m B_m = h G[:, 2:4] A[2:4, 4:10] (B_m has zero
// rows 0, 1), x+ = x + h G f. The covariance entries: Phi - I from its Q15.48 word alone, Psi
// from y = G[:, 2:4] A[2:4, k] (Q15.48) times the exact h, each a 31-bit mantissa as for the
// other schemes (after predict()'s zoh_exponential(), in a sibling frame).
[[gnu::noinline]] void Ekf::zoh_transition(Wide h) noexcept {
  const EkfVector& a2 = t_[0];
  const EkfVector& a3 = t_[1];
  // fb_ stays zero (the scheme is fixed at construction): Phi's top rows are not beta times
  // its bottom rows.
  for (std::size_t i = 0; i < 4; ++i) {
    Wide acc = 0;
    for (std::size_t k = 0; k < 4; ++k)  // the products inlined: detail::mul_shift's values
      acc = add(acc, ebike::fixed::detail::mul_shift_signed<kZohFrac>(zoh_.g[i][k], fx_[k]));
    dx_[i] = mulp(h, acc);
    // Two loops, so that the constant factor of Phi's entries folds into f_entry (inlined on
    // x86-64); the entries keep their order.
    std::uint32_t cnt = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      const Wide x = zoh_.e1[i][k];
      if (!pinned_[k] && x != 0) fe_[i][cnt++] = f_entry(i, k, x, 1, kZohFrac - kStateFrac);
    }
    for (std::size_t k = 4; k < kEkfStates; ++k) {
      if (pinned_[k]) continue;
      const Wide x = add(mulp(zoh_.g[i][2], a2[k]), mulp(zoh_.g[i][3], a3[k]));
      if (x != 0) fe_[i][cnt++] = f_entry(i, k, x, h, kZohFrac);
    }
    fn_[i] = cnt;
  }
  for (std::size_t i = 0; i < 4; ++i) x_[i] = add(x_[i], dx_[i]);
}
#endif

// Explicit Euler (sec. 3.2.3): F = I + hA, x+ = x + h f(x), P+ = F P F^T + Q h, on the block form
// F = [[Phi, Psi], [0, I]] (docs/cvt-estimator.md): only rows 0..3 of F differ from I, rows 0
// and 1 of hA hold one entry (h on the speed), rows 2 and 3 at most nine (A[:, w_sun] = 0:
// nothing in the model depends on w_sun). In the scaled domain F~_ik = F_ik 2^(c_i - c_k);
// the identity part is added exactly and each entry of hA~ is a 31-bit mantissa (mul_s32).
void Ekf::predict(Wide h) noexcept {
  // Three frames side by side, not nested: the M0+ stack budget.
  model_step();
  build_transition(h, dload_dw_, dload_da_);
#if EBIKE_FIXED_CVT_ZOH
  if (k_.scheme == Discretisation::kZoh) {
    detail::zoh_exponential(t_[0], t_[1], h, zoh_);  // rows 2, 3 of A (t_)
    zoh_transition(h);
  } else if (k_.scheme != Discretisation::kExplicitEuler) {
    implicit_transition(h);
  }
#else
  if (k_.scheme != Discretisation::kExplicitEuler) implicit_transition(h);  // kZoh: Tustin
#endif
  propagate_covariance(h);
}

// The model (float ekf_model, drivetrain.hpp): f (into fx_), dT_cyc/dx (into z_) and the load
// slopes; the state step is taken with the transition (build_transition()).
[[gnu::noinline]] void Ekf::model_step() noexcept {
  const BinaryAngle ca = detail::rad_to_angle(crank_angle());
  const BinaryAngle c = ca + ca + detail::rad_to_angle(x_[kCycPhase]);
  const Wide sin_c = sin_q32(c), cos_c = cos_q32(c);
  const BinaryAngle ga = detail::rad_to_angle(x_[kGradient]);
  const Wide sin_a = sin_q32(ga), cos_a = cos_q32(ga);
  const Wide v = mul(x_[kOmegaCarrier], k_.wheel_radius_m);
  const Wide abs_v = abs_w(v);
  const Wide u = mul(v, k_.inv_static_band);
  const Wide s = clamp_abs(u, kOne);
  const Wide ds = abs_w(u) < kOne ? k_.inv_static_band : 0;
  const Wide mgcr_cos = mul(k_.mg_cr_r, cos_a);
  const Wide load = add(add(mul(k_.mg_r, sin_a), mul(mgcr_cos, s)),
                        add(mul(mul(k_.cv_r, v), cos_a), mul(mul(k_.half_cxa_r, v), abs_v)));
  const Wide dload_dw = mul(add(add(mul(mgcr_cos, ds), mul(k_.cv_r, cos_a)), mul(k_.cxa_r, abs_v)),
                            k_.wheel_radius_m);
  const Wide dload_da =
      sub(mul(k_.mg_r, cos_a), mul(add(mul(k_.mg_cr_r, s), mul(k_.cv_r, v)), sin_a));
  const Wide shape = (sin_c + kOne) / 2;
  const Wide tcyc = add(x_[kCycOffset], mul(x_[kCycMax], shape));
  const Wide qs = add(mul(x_[kTorqueMg1], k_.inv_kms), mul(k_.gs, tcyc));
  const Wide qc = sub(add(mul(k_.gc, tcyc), x_[kTorqueMg2]), load);
  const Wide f2 = add(mul(k_.i11, qs), mul(k_.i12, qc));
  const Wide f3 = add(mul(k_.i12, qs), mul(k_.i22, qc));

  // Rows 2, 3 of A: A[r][j] = M^-1[r] . (dQ_sun/dx_j, dQ_carrier/dx_j). The rider torque enters
  // both generalised forces through gs, gc, so its columns are a_r dT_cyc/dx_j with the host's
  // a_2 = i11 gs + i12 gc, a_3 = i12 gs + i22 gc; the others are single constants or slopes.
  const Wide dt_dcrank = mul(x_[kCycMax], cos_c);
  EkfVector& dtcyc = z_;  // dT_cyc/dx; scratch (predict never runs inside an update)
  dtcyc.fill(0);
  dtcyc[kThetaSun] = mul(dt_dcrank, k_.gs);
  dtcyc[kThetaCarrier] = mul(dt_dcrank, k_.gc);
  dtcyc[kCycOffset] = kOne;
  dtcyc[kCycMax] = shape;
  dtcyc[kCycPhase] = mul_shift_k<kStateFrac + 1>(x_[kCycMax], cos_c);
  dload_dw_ = dload_dw;
  dload_da_ = dload_da;

  fx_ = {x_[kOmegaSun], x_[kOmegaCarrier], f2, f3};  // f(x) on the mechanical states
}

#if EBIKE_EKF_SPECIALISE
namespace {
// mul_s32 for shift in [33, 64] (its first branch, the same result): never saturates, since
// |hi| <= 2^62 + 2^31 and the shift is at least one.
Wide mul_s32_right(Wide a, std::int32_t m, int shift) noexcept {
  const Wide ah = a >> 32;
  const Wide lo = static_cast<Wide>(static_cast<std::uint64_t>(a) & 0xFFFFFFFFULL) * m;
  const Wide hi = ah * m + (lo >> 32);
  const int k = shift - 32;
  return (hi + (Wide{1} << (k - 1))) >> k;
}

// The fast path of propagate_covariance(): the same products and the same sums without the
// saturation, valid when no partial sum can leave the range. That is decided after the loop,
// from the magnitudes actually read (OR of a ^ (a >> 63) bounds every |a| by 2^bits):
// - every hA~ entry has shift >= 33, so |m 2^-shift| < 2^31 2^-33 = 1/4 (the caller checks);
// - |P~| <= 2^57 on every entry read: each term |P~ m 2^-shift| + 1/2 <= 2^55 + 1, and a row
//   has at most 10 entries, so |T~| <= 2^57 + 10 (2^55 + 1) < 2^59;
// - the top-left block then sums T~ and at most 10 terms |T~| / 4 + 1/2: < 2^59 + 10 (2^57 +
//   1/2) < 2^60.9. No partial sum saturates, so plain sums equal the saturating ones bit for
//   bit.
// The sums run in uint64 (wrapping, defined) so that an out-of-bound input cannot overflow a
// signed sum before the check rejects it; then the caller runs the saturating loops.
// The implicit schemes' rows 0, 1 (one entry or none) add beta' (< 1/4, same rescaling) times
// T~_(i+2) (< 2^59): |T~| < 2^57 + 2^55 + 1 + 2^57 < 2^59 still; in the top-left block they
// add beta' P~+_(i,j+2) (< 2^61 / 4): < 2^59 + 2^57 + 1 + 2^59 < 2^61.
template <bool kDense>
bool propagate_rank4(const EkfMatrix& p, std::array<EkfVector, 4>& t,
                     const std::array<std::array<detail::FEntry, kEkfStates>, 4>& fe,
                     const std::array<std::uint32_t, 4>& fn,
                     const std::array<detail::FEntry, 2>& fb,
                     const std::array<std::uint8_t, kEkfStates>& live, std::size_t n) noexcept {
  std::uint64_t mag = 0;
  for (std::size_t jj = 0; jj < n; ++jj) {
    const std::size_t j = kDense ? jj : live[jj];
    for (std::size_t q = 0; q < 4; ++q) {
      const std::size_t i = row_order(q);
      const Wide p0 = p[i][j];
      mag |= static_cast<std::uint64_t>(p0 ^ (p0 >> 63));
      auto acc = static_cast<std::uint64_t>(p0);
      for (std::uint32_t e = 0; e < fn[i]; ++e) {
        const detail::FEntry& f = fe[i][e];
        const Wide a = p[f.col][j];
        mag |= static_cast<std::uint64_t>(a ^ (a >> 63));
        acc += static_cast<std::uint64_t>(mul_s32_right(a, f.m, f.shift));
      }
      if (i < 2 && fb[i].m != 0)  // beta' T~_(i+2), |T~| < 2^59: see above
        acc += static_cast<std::uint64_t>(mul_s32_right(t[i + 2][j], fb[i].m, fb[i].shift));
      t[i][j] = static_cast<Wide>(acc);
    }
  }
  return mag < (std::uint64_t{1} << 57);
}

// The top-left block of propagate_covariance() after propagate_rank4() (or its vector twin)
// accepted: the same products, plain sums (bounded there). Row j's entries are read into
// locals once for its j + 1 sums.
void top_left_unsaturated(EkfMatrix& p, const std::array<EkfVector, 4>& t,
                          const std::array<std::array<detail::FEntry, kEkfStates>, 4>& fe,
                          const std::array<std::uint32_t, 4>& fn,
                          const std::array<detail::FEntry, 2>& fb) noexcept {
  for (std::size_t q = 0; q < 4; ++q) {
    const std::size_t j = row_order(q);
    const std::uint32_t n = fn[j];
    std::array<std::int32_t, kEkfStates> m{};
    std::array<int, kEkfStates> sh{};
    std::array<std::uint32_t, kEkfStates> col{};
    for (std::uint32_t e = 0; e < n; ++e) {
      m[e] = fe[j][e].m;
      sh[e] = fe[j][e].shift;
      col[e] = fe[j][e].col;
    }
    const bool beta = j < 2 && fb[j & 1U].m != 0;
    for (std::size_t i = 0; i <= j; ++i) {
      Wide acc = t[i][j];
      for (std::uint32_t e = 0; e < n; ++e) acc += mul_s32_right(t[i][col[e]], m[e], sh[e]);
      // beta' P~+_(i,j+2) (computed before: i <= j < j + 2)
      if (beta) acc += mul_s32_right(p[i][j + 2], fb[j & 1U].m, fb[j & 1U].shift);
      p[i][j] = acc;
      p[j][i] = acc;
    }
  }
}
}  // namespace
#endif

// P~+ = F~ P~ F~^T + Q h with the hA~ rows of predict() (its own frame: the M0+ stack budget).
[[gnu::noinline]] void Ekf::propagate_covariance(Wide h) noexcept {
  std::array<EkfVector, 4>& t = t_;
#if EBIKE_EKF_SPECIALISE
  // The fast path needs every entry as m 2^-shift with shift >= 33. An entry with a smaller
  // shift whose mantissa has room is rescaled exactly (m 2^d / 2^(shift + d): every product
  // rounds to the same value); then |m 2^-shift| < 2^31 2^-33 = 1/4 for all.
  bool scaled = true;
  const auto rescale = [&scaled](detail::FEntry& f) {
    if (f.shift >= 33) return;
    const int d = 33 - f.shift;
    const auto mag = static_cast<std::uint32_t>(f.m < 0 ? -f.m : f.m);  // |m| < 2^31
    if (d < 31 && (mag >> (31 - d)) == 0) {
      f.m = static_cast<std::int32_t>(static_cast<std::uint32_t>(f.m) << d);
      f.shift = 33;
    } else {
      scaled = false;
    }
  };
  for (std::size_t i = 0; i < 4; ++i) {
    const std::uint32_t n = fn_[i];  // a local: the stores into fe_ made fn_ reload (perf)
    for (std::uint32_t e = 0; e < n; ++e) rescale(fe_[i][e]);
  }
  // fb_ only where used (m != 0): explicit Euler's zero entries have shift 0 and cannot be
  // rescaled, and until 2026-12-12 evening that sent explicit Euler to the saturating loops on
  // every step (the "4.5 % cost of the factorisation" of docs/cvt-estimator.md "Speed").
  for (detail::FEntry& f : fb_)
    if (f.m != 0) rescale(f);
#if EBIKE_FIXED_EKF_SIMD
  // The vector kernel runs all ten columns (pinned ones are zero in P~ and give zero in T~,
  // which nothing reads): the same T~ on the live columns and the same bound decision.
  const bool fast =
      scaled && (simd_ ? detail::propagate_rows_avx512(p_, t, fe_, fn_, fb_)
                       : (n_live_ == kEkfStates
                              ? propagate_rank4<true>(p_, t, fe_, fn_, fb_, live_, kEkfStates)
                              : propagate_rank4<false>(p_, t, fe_, fn_, fb_, live_, n_live_)));
#else
  const bool fast = scaled && (n_live_ == kEkfStates
                                   ? propagate_rank4<true>(p_, t, fe_, fn_, fb_, live_, kEkfStates)
                                   : propagate_rank4<false>(p_, t, fe_, fn_, fb_, live_, n_live_));
#endif
#else
  constexpr bool fast = false;
#endif
  // T~ = F~[0:4, :] P~ = P~[0:4, :] + hA~ P~, over the unpinned columns (pinned ones are 0);
  // the implicit schemes' rows 0, 1 add beta' T~_(i+2) (fb_, implicit_transition()).
  if (!fast) {
    for (std::size_t jj = 0; jj < n_live_; ++jj) {
      const std::size_t j = live_[jj];
      for (std::size_t q = 0; q < 4; ++q) {
        const std::size_t i = row_order(q);
        Wide acc = p_[i][j];
        for (std::uint32_t e = 0; e < fn_[i]; ++e) {
          const detail::FEntry& f = fe_[i][e];
          acc = add(acc, mul_s32(p_[f.col][j], f.m, f.shift));
        }
        if (i < 2 && fb_[i].m != 0) acc = add_product(acc, t[i + 2][j], fb_[i]);
        t[i][j] = acc;
      }
    }
  }
  // The live count in a local: the stores to p_ cannot alias it then (perf: n_live_ was
  // reloaded after every store). A local copy of live_ too was 368 B more on aarch64.
  const std::size_t n_live = n_live_;
  const std::array<std::uint8_t, kEkfStates>& live = live_;
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t jj = 0; jj < n_live; ++jj) {
      const std::size_t j = live[jj];
      if (j < 4) continue;
      p_[i][j] = t[i][j];
      p_[j][i] = t[i][j];
    }
    // P~+ top-left = T~ F~[0:4, :]^T, upper triangle, mirrored (exact symmetry). Columns 2, 3
    // first: the implicit schemes' columns 0, 1 add beta' P~+_(i,j+2), by the same identity.
#if EBIKE_EKF_SPECIALISE
  if (fast) {
    top_left_unsaturated(p_, t, fe_, fn_, fb_);
  } else
#endif
  {
    for (std::size_t q = 0; q < 4; ++q) {
      const std::size_t j = row_order(q);
      for (std::size_t i = 0; i <= j; ++i) {
        Wide acc = t[i][j];
        for (std::uint32_t e = 0; e < fn_[j]; ++e) {
          const detail::FEntry& f = fe_[j][e];
          acc = add(acc, mul_s32(t[i][f.col], f.m, f.shift));
        }
        // beta' P~+_(i,j+2) (computed above: i <= j < j + 2)
        if (j < 2 && fb_[j].m != 0) acc = add_product(acc, p_[i][j + 2], fb_[j]);
        p_[i][j] = acc;
        p_[j][i] = acc;
      }
    }
  }
#if EBIKE_FIXED_EKF_SIMD
  // Q h per state, recomputed only when h changes (every sample at the nominal rate has the
  // same h): the same products, 10 calls fewer per step.
  if (h != qh_step_) {
    for (std::size_t i = 0; i < kEkfStates; ++i) qh_[i] = mul(k_.process_density[i], h);
    qh_step_ = h;
  }
  for (std::size_t i = 0; i < kEkfStates; ++i)
    if (active_[i] || i < 4) p_[i][i] = add(p_[i][i], qh_[i]);
#else
  for (std::size_t i = 0; i < kEkfStates; ++i)
    if (active_[i] || i < 4) p_[i][i] = add(p_[i][i], mul(k_.process_density[i], h));
#endif
}

// Scalar Joseph update (float update_scalar) in the scaled domain: u~_i = u_i 2^(c_i + c_y),
// s~ = s 2^(2 c_y), k~_i = u~_i / s~ = k_i 2^(c_i - c_y), and
//   P~'_ij = P~_ij - u~_i k~_j - k~_i z~_j,  z~ = u~ - s~ k~,
// the float form. Two gains, both from one reciprocal R of s~ refined to ~2^-60:
// - the state step x_i += k_i nu = u~_i w 2^(c_y - c_i) uses w = nu / s~ rounded to a 32-bit
//   mantissa (relative error <= 2^-32: the bound (a) of the equivalence tolerance);
// - P uses k~' = u~ R32 as one block of 31-bit mantissas (K_j 2^-shP). The Joseph form is the
//   exact covariance for any gain, and its first-order sensitivity to the gain is zero at
//   k = u / s: with k' = k + d it equals the optimal-gain P plus s d d^T, here below
//   2^-62 max P~_ii, i.e. <= 1 LSB. So the coarse block gain costs P nothing.
int Ekf::update_scalar(std::size_t channel, Wide innovation, std::uint32_t nh,
                       std::uint32_t& faults, Wide extra_variance) noexcept {
  const int cy = kChannelScale[channel];
  const std::array<detail::HEntry, 2>& hr = hm_[channel];
  EkfVector& u = u_;
#if EBIKE_FIXED_EKF_SIMD
  // Under the vector Joseph kernel P~ keeps only its upper triangle during correct() (mirrored
  // at its end): a column entry below the diagonal is read from its row.
  const auto pc = [this](std::size_t i, std::size_t c) {
    return simd_ && i > c ? p_[c][i] : p_[i][c];
  };
#else
  const auto pc = [this](std::size_t i, std::size_t c) { return p_[i][c]; };
#endif
  // A unit coefficient at equal scales (the torque channels) is a copy of P~'s column.
  const bool unit = nh == 1 && hr[0].mag == 0x80000000U && hr[0].shift == 31 && hr[0].neg_mask == 0;
#if EBIKE_FIXED_EKF_SIMD
  // The vector passes (ekf_simd.hpp) where their preconditions hold, else the loops below.
  const bool u_done =
      simd_ && (simd_off_ & detail::kPassURow) == 0 && detail::u_row_avx512(p_, hr, nh, unit, u);
#else
  constexpr bool u_done = false;
#endif
  for (std::size_t ii = 0; ii < n_live_ && !u_done; ++ii) {
    const std::size_t i = live_[ii];
    if (unit) {
      u[i] = pc(i, hr[0].col);
      continue;
    }
    Wide acc = mul_u32(negate_if(pc(i, hr[0].col), hr[0].neg_mask), hr[0].mag, hr[0].shift);
    if (nh > 1)
      acc = add(acc, mul_u32(negate_if(pc(i, hr[1].col), hr[1].neg_mask), hr[1].mag, hr[1].shift));
    u[i] = acc;
  }
  Wide s = unit ? u[hr[0].col]
                : mul_u32_any(negate_if(u[hr[0].col], hr[0].neg_mask), hr[0].mag, hr[0].shift);
  if (nh > 1)
    s = add(s, mul_u32_any(negate_if(u[hr[1].col], hr[1].neg_mask), hr[1].mag, hr[1].shift));
  s = add(s, add(k_.measurement_variance[channel], extra_variance));
  if (s <= 0) {
    faults |= ekf_fault::kNonFiniteMeasurement;
    return -1;
  }
  // R = 2^125 / S with S = s~ 2^n in [2^62, 2^63): a 32-bit estimate r0 = 2^94 / S (relative
  // error <= 2^-31) and one Newton step R = r0 2^31 (1 + e), e = 1 - S r0 2^-94 (error squared,
  // ~2^-62, plus the roundings: |R - 2^125 / S| / R < 2^-60).
  const int n = std::countl_zero(static_cast<std::uint64_t>(s)) - 1;
  const std::uint64_t big_s = static_cast<std::uint64_t>(s) << n;
  const std::uint64_t s_hi = (big_s + (std::uint64_t{1} << 30)) >> 31;    // [2^31, 2^32]
  const std::uint64_t r0 = ((std::uint64_t{1} << 63) + s_hi / 2) / s_hi;  // [2^31, 2^32]
  const ebike::fixed::detail::U128 sr = ebike::fixed::detail::mul_wide(big_s, r0);
  const auto t62 = static_cast<Wide>((sr.hi << 32) | (sr.lo >> 32));  // S r0 2^-32 ~ 2^62
  const Wide e62 = (Wide{1} << 62) - t62;                             // e 2^62, |e| < 2^-29
#if EBIKE_EKF_SPECIALISE
  // (x86-64: the branch-free product inline, on the update's dependence chain; the same value)
  const std::uint64_t big_r =
      (r0 << 31) + static_cast<std::uint64_t>(
                       ebike::fixed::detail::mul_shift_signed<31>(static_cast<Wide>(r0), e62));
#else
  const std::uint64_t big_r =
      (r0 << 31) + static_cast<std::uint64_t>(detail::mul_shift(static_cast<Wide>(r0), e62, 31));
#endif
  // w = nu / s~ = nu R 2^(n - 125): a 32-bit mantissa and its sign.
  const Wide nu_sign = innovation < 0 ? -1 : 0;
  const Mant w = normalise(ebike::fixed::detail::mul_wide(
                               static_cast<std::uint64_t>(negate_if(innovation, nu_sign)), big_r),
                           125 - n, 32);
  // nis = nu^2 / s (Q31.32) = |nu| w 2^(2 c_y - 32).
  const Wide nis = mul_u32_any(negate_if(innovation, nu_sign), w.mag, w.shift + 32 - 2 * cy);
  nis_[channel] = nis;
  if (!(nis <= k_.gate_nis)) {
    ++rejects_[channel];
    faults |= ekf_fault::kGated;
    if (rejects_[channel] < k_.resync_after_rejects) return -1;
    faults |= ekf_fault::kResync;
  }
  rejects_[channel] = 0;
  // State: x_i += u~_i w 2^(c_y - c_i) on the active states.
#if EBIKE_FIXED_EKF_SIMD
  const bool x_done = simd_ && (simd_off_ & detail::kPassStateStep) == 0 &&
                      detail::state_step_avx512(x_, u, active_mask_, nu_sign, w.mag, w.shift - cy);
#else
  constexpr bool x_done = false;
#endif
  for (std::size_t ii = 0; ii < n_live_ && !x_done; ++ii) {
    const std::size_t i = live_[ii];
    if (!active_[i]) continue;
    const int shift = w.shift + kCovScale[i] - cy;
#if EBIKE_EKF_SPECIALISE
    if (shift >= 0 && shift <= 64) {  // mul_u32_any's first case, inlined
      x_[i] = add(x_[i], mul_u32(negate_if(u[i], nu_sign), w.mag, shift));
      continue;
    }
#endif
    x_[i] = add(x_[i], mul_u32_any(negate_if(u[i], nu_sign), w.mag, shift));
  }
  // Covariance gain as a block: K_j = u~_j R32 2^-t with t = max(32, bits(max |u~|) + 1), so
  // |K_j| < 2^31, and k~'_j = K_j 2^-shP, shP = 94 - n - t (R32 = R 2^-31 < 2^32).
#if EBIKE_FIXED_EKF_SIMD
  if (simd_ && (simd_off_ & detail::kPassGains) == 0) {
    const detail::GainInputs gi{active_mask_, n, big_r, s, live_mask_};
    if ((simd_off_ & detail::kPassJoseph) != 0) {
      const int shv = detail::gains_avx512(u, gi, kq_, z_);
      if (shv >= 0) return shv;
    } else {
      // The gains and, where its fast path accepts, the Joseph update in one kernel (the
      // vectors stay in registers): then nothing is left for joseph().
      const detail::GainsJoseph gj = detail::gains_joseph_avx512(p_, u, gi, kq_, z_, p_mag_);
      if (gj.applied) return kCovarianceUpdated;
      if (gj.sh >= 0) return gj.sh;
    }
  }
#endif
  Wide umax = 0;
  for (std::size_t ii = 0; ii < n_live_; ++ii) {
    const std::size_t i = live_[ii];
    if (active_[i]) umax = abs_w(u[i]) > umax ? abs_w(u[i]) : umax;
  }
  const int ub = 64 - std::countl_zero(static_cast<std::uint64_t>(umax));
  int t = ub + 1 > 32 ? ub + 1 : 32;
  int sh = 94 - n - t;
  if (sh < 0) {  // |k~| >= 2^31 (a degenerate s~): saturate the gain; Joseph keeps P valid
    t += -sh;
    sh = 0;
  }
  const std::uint64_t r32_wide = big_r >> 31;
  const auto r32 = static_cast<std::uint32_t>(r32_wide > 0xFFFFFFFFULL ? 0xFFFFFFFFULL : r32_wide);
  std::array<std::int32_t, kEkfStates>& kq = kq_;
  EkfVector& z = z_;
  for (std::size_t ii = 0; ii < n_live_; ++ii) {
    const std::size_t j = live_[ii];
    std::int32_t kj = 0;
    if (active_[j]) {
      const Wide k64 = t <= 64 ? mul_u32(u[j], r32, t) : 0;
      kj = static_cast<std::int32_t>(clamp_abs(k64, 0x7FFFFFFF));
    }
    kq[j] = kj;
    z[j] = sub(u[j], mul_s32(s, kj, sh));
  }
  return sh;
}

namespace {
// v = m 2^e with |m| < 2^31 (rounded to nearest), as a Joseph term's mantissa with the right
// shift sh - e of its product and that shift's rounding constant (Ekf::joseph()).
detail::Term split_term(Wide v, int sh) noexcept {
  const int b = 64 - std::countl_zero(static_cast<std::uint64_t>(abs_w(v)));
  int e = b > 31 ? b - 31 : 0;  // v = m 2^e, |m| < 2^31
  Wide m = e == 0 ? v : ((v + (Wide{1} << (e - 1))) >> e);
  if (m > 0x7FFFFFFF || m < -0x7FFFFFFF) {  // rounding carried to 2^31: halving is exact
    m /= 2;
    ++e;
  }
  const int shift = sh - e;  // >= 0: b < 31 + sh
  return detail::Term{m, shift, shift > 0 ? Wide{1} << (shift - 1) : 0};
}

// The fast path of Ekf::joseph(): P~_ij -= round(U_i K_j 2^-su_i) + round(Z_j K_i 2^-sz_j) over
// the upper triangle of the live states, mirrored. um, zm, kc are indexed by the position in
// live; kDense: every state is live (live = identity).
template <bool kDense>
void joseph_rank2(EkfMatrix& p, const std::array<std::uint8_t, kEkfStates>& live, std::size_t n,
                  const std::array<detail::Term, kEkfStates>& um,
                  const std::array<detail::Term, kEkfStates>& zm, const EkfVector& kc) noexcept {
  for (std::size_t jj = 0; jj < n; ++jj) {
    const std::size_t j = kDense ? jj : live[jj];
    const Wide kj = kc[jj];
    const detail::Term zj = zm[jj];
    for (std::size_t ii = 0; ii <= jj; ++ii) {
      const std::size_t i = kDense ? ii : live[ii];
      const detail::Term& ui = um[ii];
      const Wide d = ((ui.m * kj + ui.half) >> ui.shift) + ((zj.m * kc[ii] + zj.half) >> zj.shift);
      const Wide v = sub(p[i][j], d);
      p[i][j] = v;
      p[j][i] = v;
    }
  }
}
}  // namespace

// P~_ij -= u~_i k~'_j + k~'_i z~_j over the upper triangle of the unpinned states, mirrored (its
// own frame: the M0+ stack budget).
[[gnu::noinline]] void Ekf::joseph(int sh) noexcept {
  const EkfVector& u = u_;
  const EkfVector& z = z_;
  const std::array<std::int32_t, kEkfStates>& kq = kq_;
  // The rank-two correction u~_i k~'_j + k~'_i z~_j with u~ and z~ as 31-bit mantissas too
  // (each with its own exponent), so that each term is one 32 x 32 -> 64-bit product:
  // u~_i = U_i 2^eu_i, term = round(U_i K_j 2^-(sh - eu_i)). The mantissas cost a relative
  // 2^-31 per term (u~_i k~'_j <= sqrt(P~_ii P~_jj) by Cauchy-Schwarz, so <= 2^-31 of the
  // entry's natural scale per update, the order of P~'s own LSB at the small variances; the
  // bound is in docs/cvt-estimator.md). Valid while no term reaches 2^62: |u~|, |z~| <
  // 2^(31 + sh), decided once per update; otherwise the 64 x 32 kernel below.
#if EBIKE_FIXED_EKF_SIMD
  // The vector kernel takes the same decision, splits and updates the upper triangle
  // (ekf_simd.hpp); where it declines, the saturating loop below runs.
  if (simd_) {
    if ((simd_off_ & detail::kPassJoseph) == 0 &&
        detail::joseph_update_avx512(p_, u, z, kq, detail::JosephShape{live_mask_, sh}, p_mag_))
      return;
    p_mag_ = -1;  // the loops below change P~
  }
#endif
  Wide zmax = 0, uall = 0;
  for (std::size_t ii = 0; ii < n_live_; ++ii) {
    const std::size_t i = live_[ii];
    zmax = abs_w(z[i]) > zmax ? abs_w(z[i]) : zmax;
    uall = abs_w(u[i]) > uall ? abs_w(u[i]) : uall;
  }
  const int zb = 64 - std::countl_zero(static_cast<std::uint64_t>(zmax));
  const int ua = 64 - std::countl_zero(static_cast<std::uint64_t>(uall));
  if (ua < 31 + sh && zb < 31 + sh) {
    std::array<detail::Term, kEkfStates>& um = um_;
    std::array<detail::Term, kEkfStates>& zm = zm_;
    const auto split = [sh](Wide v) { return split_term(v, sh); };
    // Compact copies indexed by the position in live_ (the loops below then read contiguous
    // arrays; with every state live the index map is the identity and is dropped).
    EkfVector& kc = kg_;  // scratch (fold_sine_into_offset() never runs inside an update)
    for (std::size_t ii = 0; ii < n_live_; ++ii) {
      const std::size_t i = live_[ii];
      um[ii] = split(u[i]);
      zm[ii] = split(z[i]);
      kc[ii] = kq[i];
    }
#if EBIKE_EKF_SPECIALISE
    if (n_live_ == kEkfStates) {
      joseph_rank2<true>(p_, live_, kEkfStates, um, zm, kc);
      return;
    }
#endif
    joseph_rank2<false>(p_, live_, n_live_, um, zm, kc);
    return;
  }
  for (std::size_t jj = 0; jj < n_live_; ++jj) {
    const std::size_t j = live_[jj];
    const std::int32_t kj = kq[j];
    const Wide zj = z[j];
    for (std::size_t ii = 0; ii <= jj; ++ii) {
      const std::size_t i = live_[ii];
      const Wide d = add(mul_s32_call(u[i], kj, sh), mul_s32_call(zj, kq[i], sh));
      p_[i][j] = sub(p_[i][j], d);
      p_[j][i] = p_[i][j];
    }
  }
}

// Angle re-basing (float Ekf::rebase_angles for the derivation): n_m whole MG1 turns and n_k
// whole crank turns out of theta_sun and theta_carrier, d_sun = 2 pi K_ms n_m and d_carrier =
// (2 pi K_rc n_k + rho d_sun) / (1 + rho), with the per-turn constants in Q7.56 so that each
// d is rounded once (<= 1 LSB for any n); the unwrapped sensor counts move by exactly n 2^32.
[[gnu::cold]] [[gnu::noinline]] void Ekf::rebase_angles() noexcept {
  if (abs_w(x_[kThetaSun]) <= k_.rebase_above_rad &&
      abs_w(x_[kThetaCarrier]) <= k_.rebase_above_rad)
    return;
  const auto turns = [](Wide rad) {  // trunc(rad / 2 pi)
    const Wide counts = detail::mul_shift(rad, kInvTwoPiQ63, 63);
    return counts < 0 ? -((-counts) >> 32) : counts >> 32;
  };
  const Wide n_m = turns(mul(x_[kThetaSun], k_.inv_kms));
  const Wide n_k = turns(crank_angle());
  constexpr int kToQ32 = kTurnFrac - kStateFrac;
  const Wide d_sun = detail::mul_shift(n_m, k_.sun_per_mg1_turn, kToQ32);
  const Wide d_carrier = add(detail::mul_shift(n_k, k_.carrier_per_crank_turn, kToQ32),
                             detail::mul_shift(n_m, k_.carrier_per_mg1_turn, kToQ32));
  x_[kThetaSun] = sub(x_[kThetaSun], d_sun);
  x_[kThetaCarrier] = sub(x_[kThetaCarrier], d_carrier);
  mg1_counts_ = sub(mg1_counts_, n_m * (Wide{1} << 32));
  crank_counts_ = sub(crank_counts_, n_k * (Wide{1} << 32));
  ++rebases_;
}

void Ekf::condition(std::uint32_t& faults) noexcept {
  rebase_angles();  // before the bounds, so that the angles never reach theirs
  const Wide phase = detail::wrap_pi(x_[kCycPhase]);
  if (phase != x_[kCycPhase]) torque_cached_ = false;
  x_[kCycPhase] = phase;
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    const Wide lim = k_.state_limit[i];
    if (abs_w(x_[i]) > lim) {
      x_[i] = clamp_abs(x_[i], lim);
      torque_cached_ = false;
      faults |= ekf_fault::kStateClamped;
    }
  }
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    if (pinned_[i]) continue;
    const Wide v = p_[i][i];
    if (v < k_.variance_min[i]) {
      p_[i][i] = k_.variance_min[i];
      faults |= ekf_fault::kVarianceClamped;
    } else if (v > k_.variance_max[i]) {
      // Congruence D P D with d_i = sqrt(max / v) < 1: ratio in Q0.62, its root in Q0.31.
      const auto ratio = static_cast<std::uint64_t>(div_q(k_.variance_max[i], v, 62));
      const auto c = static_cast<Wide>(ebike::fixed::detail::isqrt(ratio).root);
      for (std::size_t j = 0; j < kEkfStates; ++j) {
        p_[i][j] = detail::mul_shift(p_[i][j], c, 31);
        p_[j][i] = detail::mul_shift(p_[j][i], c, 31);
      }
      p_[i][i] = k_.variance_max[i];
      faults |= ekf_fault::kVarianceClamped;
    }
  }
}

Estimate Ekf::make_estimate(std::uint32_t faults) const noexcept {
  Estimate e;
  e.mode = mode_;
  e.fault_bits = faults;
  if (!initialised_) return e;
  e.cyclist_torque_nm = to_q<Torque>(torque_cached_ ? torque_cache_ : cyclist_torque());
  e.cyclist_offset_nm = to_q<Torque>(x_[kCycOffset]);
  e.cyclist_max_nm = to_q<Torque>(x_[kCycMax]);
  e.cyclist_phase_rad = to_q<Phase>(x_[kCycPhase]);
  e.crank_angle = detail::rad_to_angle(crank_angle());
  e.crank_speed_rad_s =
      to_q<ShaftSpeed>(add(mul(k_.gs, x_[kOmegaSun]), mul(k_.gc, x_[kOmegaCarrier])));
  e.wheel_speed_rad_s = to_q<ShaftSpeed>(x_[kOmegaCarrier]);
  e.bike_speed_mps = to_q<BikeSpeed>(mul(x_[kOmegaCarrier], k_.wheel_radius_m));
  e.mg1_speed_rad_s = to_q<MotorSpeed>(mul(x_[kOmegaSun], k_.inv_kms));
  e.gradient_rad = to_q<Gradient>(x_[kGradient]);
  e.valid = steps_since_init_ >= 50;
  return e;
}

// The five scalar updates in the float filter's order (a separate frame from step() and
// predict(): the Cortex-M0+ stack budget).
[[gnu::noinline]] void Ekf::correct(const Measurement& m, std::uint32_t invalid_channels,
                                    Wide crank_u, Wide mg1_u, std::uint32_t& faults) noexcept {
  // The gain and state step, then the covariance update in a sibling frame (M0+ stack).
  const auto update = [this](std::size_t channel, Wide innovation, std::uint32_t nh,
                             std::uint32_t& f, Wide extra) {
    const int sh = update_scalar(channel, innovation, nh, f, extra);
    if (sh >= 0) joseph(sh);
  };
#if EBIKE_FIXED_EKF_SIMD
  p_mag_ = -1;  // P~ was predicted since the last update
#endif
  const bool crank_ok = (invalid_channels & ekf_invalid::kCrankAngle) == 0;
  const bool mg1_angle_ok = (invalid_channels & ekf_invalid::kMg1Angle) == 0;
  const bool mg1_speed_ok = (invalid_channels & ekf_invalid::kMg1Speed) == 0;
  const bool mg1_torque_ok = (invalid_channels & ekf_invalid::kMg1Torque) == 0;
  const bool mg2_ok = (invalid_channels & ekf_invalid::kMg2Torque) == 0;
  if (crank_ok) {
    update(0, detail::wrap_pi(sub(crank_u, crank_angle())), 2, faults, 0);
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (mg1_angle_ok) {
    update(1, detail::wrap_pi(sub(mg1_u, mul(x_[kThetaSun], k_.inv_kms))), 1, faults, 0);
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  // Sec. 5.1: the sensorless speed and torque are poor below 10 rpm; R grows by
  // (w sigma)^2, w = 1 - |w_MG1| / low_speed (float twin), scaled by 2^(2 c_y) on the host.
  const Wide mg1_w =
      mg1_speed_ok ? Wide{m.mg1_speed_rad_s.raw()} << 13 : mul(x_[kOmegaSun], k_.inv_kms);
  const Wide low = clamp_abs(sub(kOne, mul(abs_w(mg1_w), k_.inv_low_speed)), kOne);
  const Wide low2 = low > 0 ? mul(low, low) : 0;
  if (mg1_speed_ok) {
    update(2, sub(Wide{m.mg1_speed_rad_s.raw()} << 13, mul(x_[kOmegaSun], k_.inv_kms)), 1, faults,
           mul(low2, k_.low_speed_speed_variance));
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (mg1_torque_ok) {
    update(3, sub(Wide{m.mg1_torque_nm.raw()} << 9, x_[kTorqueMg1]), 1, faults,
           mul(low2, k_.low_speed_torque_variance));
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (k_.mg2_fitted && m.mg2_valid) {
    if (mg2_ok) {
      update(4, sub(Wide{m.mg2_torque_nm.raw()} << 9, x_[kTorqueMg2]), 1, faults, 0);
    } else {
      faults |= ekf_fault::kNonFiniteMeasurement;
    }
  }
#if EBIKE_FIXED_EKF_SIMD
  if (simd_) {  // the vector Joseph kernel wrote the upper triangle only
    for (std::size_t i = 1; i < kEkfStates; ++i)
      for (std::size_t j = 0; j < i; ++j) p_[i][j] = p_[j][i];
  }
#endif
}

Estimate Ekf::step(const Measurement& m, std::uint32_t invalid_channels) noexcept {
  std::uint32_t faults = 0;
  torque_cached_ = false;
  nis_ = {};
  Wide h = Wide{m.dt_s.raw()} * 2;  // Q0_31 -> Q31.32
  if (!(h > 0 && h <= k_.dt_max_s)) {
    h = k_.dt_nominal_s;
    faults |= ekf_fault::kBadDt;
  }
  // Sec. 5.4 unwrapping on binary angles: the signed 32-bit difference of two readings is the
  // step in (-half, half] turn, exactly the float unwrapper's wrap_pi of the difference.
  const bool crank_ok = (invalid_channels & ekf_invalid::kCrankAngle) == 0;
  const bool mg1_angle_ok = (invalid_channels & ekf_invalid::kMg1Angle) == 0;
  const bool mg1_speed_ok = (invalid_channels & ekf_invalid::kMg1Speed) == 0;
  const bool mg1_torque_ok = (invalid_channels & ekf_invalid::kMg1Torque) == 0;
  const bool mg2_ok = (invalid_channels & ekf_invalid::kMg2Torque) == 0;
  const auto unwrap = [](BinaryAngle a, Wide& counts, std::uint32_t& prev, bool& started) {
    if (!started) {
      started = true;
      counts = Wide{a.raw()};
    } else {
      counts = add(counts, Wide{static_cast<std::int32_t>(a.raw() - prev)});
    }
    prev = a.raw();
    return detail::counts_to_rad(counts);
  };
  const Wide crank_u =
      crank_ok ? unwrap(m.crank_angle, crank_counts_, crank_prev_, crank_started_) : 0;
  const Wide mg1_u = mg1_angle_ok ? unwrap(m.mg1_angle, mg1_counts_, mg1_prev_, mg1_started_) : 0;

  if (!initialised_) {
    if (crank_ok && mg1_angle_ok && mg1_speed_ok && mg1_torque_ok) {
      initialise(crank_u, mg1_u, m, mg2_ok);
    } else {
      faults |= ekf_fault::kNonFiniteMeasurement;
    }
    latched_ |= faults;
    return make_estimate(faults);
  }

  predict(h);

  correct(m, invalid_channels, crank_u, mg1_u, faults);
  update_modes(h);
  condition(faults);
  if (steps_since_init_ < 0xFFFFFFFFU) ++steps_since_init_;
  latched_ |= faults;
  return make_estimate(faults);
}

#if EBIKE_FIXED_EKF_SIMD
// The generic kernels behind the signatures of ekf_simd.hpp, for the tests' comparison with the
// vector ones (x86-64 only: no code on the budgeted targets).
namespace detail {

bool joseph_update_generic(EkfMatrix& p, const EkfVector& u, const EkfVector& z,
                           const std::array<std::int32_t, kEkfStates>& kq,
                           JosephShape shape) noexcept {
  const std::uint32_t live_mask = shape.live_mask;
  const int sh = shape.sh;
  std::array<std::uint8_t, kEkfStates> live{};
  std::size_t n = 0;
  for (std::size_t i = 0; i < kEkfStates; ++i)
    if ((live_mask >> i) & 1U) live[n++] = static_cast<std::uint8_t>(i);
  Wide zmax = 0, uall = 0;  // Ekf::joseph()'s decision
  for (std::size_t ii = 0; ii < n; ++ii) {
    zmax = abs_w(z[live[ii]]) > zmax ? abs_w(z[live[ii]]) : zmax;
    uall = abs_w(u[live[ii]]) > uall ? abs_w(u[live[ii]]) : uall;
  }
  const int zb = 64 - std::countl_zero(static_cast<std::uint64_t>(zmax));
  const int ua = 64 - std::countl_zero(static_cast<std::uint64_t>(uall));
  if (!(ua < 31 + sh && zb < 31 + sh)) return false;
  const EkfMatrix lower = p;
  std::array<Term, kEkfStates> um{}, zm{};
  EkfVector kc{};
  for (std::size_t ii = 0; ii < n; ++ii) {
    um[ii] = split_term(u[live[ii]], sh);
    zm[ii] = split_term(z[live[ii]], sh);
    kc[ii] = kq[live[ii]];
  }
  joseph_rank2<false>(p, live, n, um, zm, kc);
  for (std::size_t i = 1; i < kEkfStates; ++i)  // as the vector kernel: the upper triangle only
    for (std::size_t j = 0; j < i; ++j) p[i][j] = lower[i][j];
  return true;
}

void joseph_rank2_generic(EkfMatrix& p, const JosephOperands& o) noexcept {
  const EkfMatrix lower = p;
  std::array<std::uint8_t, kEkfStates> live{};
  std::array<Term, kEkfStates> um{}, zm{};
  EkfVector kc{};
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    live[i] = static_cast<std::uint8_t>(i);
    const auto su = static_cast<int>(o.us[i]), sz = static_cast<int>(o.zs[i]);
    um[i] = Term{o.um[i], su, o.uh[i]};
    zm[i] = Term{o.zm[i], sz, o.zh[i]};
    kc[i] = o.k[i];
  }
  joseph_rank2<true>(p, live, kEkfStates, um, zm, kc);
  for (std::size_t i = 1; i < kEkfStates; ++i)  // as the vector kernel: the upper triangle only
    for (std::size_t j = 0; j < i; ++j) p[i][j] = lower[i][j];
}

// update_scalar()'s state-step and gain loops as free functions over the states of the masks,
// with the vector kernels' contracts (false / -1 and nothing written where those decline), for
// the tests' edge operands; the filter runs the loops inside update_scalar().
bool state_step_generic(EkfVector& x, const EkfVector& u, std::uint32_t active_mask,
                        std::int64_t nu_sign, std::uint32_t w_mag, int shift_base) noexcept {
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    const int shift = shift_base + kCovScale[i];
    if (((active_mask >> i) & 1U) != 0 && (shift < 33 || shift > 64)) return false;
  }
  for (std::size_t i = 0; i < kEkfStates; ++i)
    if ((active_mask >> i) & 1U)
      x[i] = add(x[i], mul_u32(negate_if(u[i], nu_sign), w_mag, shift_base + kCovScale[i]));
  return true;
}

int gains_generic(const EkfVector& u, const GainInputs& in,
                  std::array<std::int32_t, kEkfStates>& kq, EkfVector& z) noexcept {
  const auto active = [&in](std::size_t i) { return ((in.active_mask >> i) & 1U) != 0; };
  Wide umax = 0;
  for (std::size_t i = 0; i < kEkfStates; ++i)
    if (active(i)) umax = abs_w(u[i]) > umax ? abs_w(u[i]) : umax;
  const int ub = 64 - std::countl_zero(static_cast<std::uint64_t>(umax));
  int t = ub + 1 > 32 ? ub + 1 : 32;
  int sh = 94 - in.n - t;
  if (sh < 0) {
    t += -sh;
    sh = 0;
  }
  if (t > 64) return -1;
  const std::uint64_t r32_wide = in.big_r >> 31;
  const auto r32 = static_cast<std::uint32_t>(r32_wide > 0xFFFFFFFFULL ? 0xFFFFFFFFULL : r32_wide);
  for (std::size_t j = 0; j < kEkfStates; ++j) {
    const std::int32_t kj =
        active(j) ? static_cast<std::int32_t>(clamp_abs(mul_u32(u[j], r32, t), 0x7FFFFFFF)) : 0;
    kq[j] = kj;
    z[j] = sub(u[j], mul_s32(in.s, kj, sh));
  }
  return sh;
}

bool propagate_rows_generic(const EkfMatrix& p, std::array<EkfVector, 4>& t, const FRows& fe,
                            const std::array<std::uint32_t, 4>& fn,
                            const std::array<FEntry, 2>& fb) noexcept {
  std::array<std::uint8_t, kEkfStates> live{};
  for (std::size_t i = 0; i < kEkfStates; ++i) live[i] = static_cast<std::uint8_t>(i);
  return propagate_rank4<true>(p, t, fe, fn, fb, live, kEkfStates);
}

}  // namespace detail
#endif

}  // namespace ebike::fixed::cvt
