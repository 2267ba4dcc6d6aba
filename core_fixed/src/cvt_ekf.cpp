// Fixed-point twin of the 10-state EKF (ebike/fixed/cvt/ekf.hpp); mirrors core_float/src/
// cvt_ekf.cpp step by step (explicit Euler). Scalings and derivations: docs/cvt-estimator.md.
#include "ebike/fixed/cvt/ekf.hpp"

#include <bit>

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

Wide add(Wide a, Wide b) noexcept {
  if (b > 0 && a > kMax - b) return kMax;
  if (b < 0 && a < -kMax - b) return -kMax;
  return a + b;
}
Wide sub(Wide a, Wide b) noexcept { return add(a, -b); }

Wide abs_w(Wide a) noexcept { return a < 0 ? -a : a; }
Wide clamp_abs(Wide v, Wide lim) noexcept { return v > lim ? lim : (v < -lim ? -lim : v); }

// Q1_30 trig result to Q31.32 (exact).
Wide q32(Q1_30 v) noexcept { return Wide{v.raw()} * 4; }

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
#define EBIKE_EKF_INLINE [[gnu::noinline]]
#endif
EBIKE_EKF_INLINE Wide mul_shift_inline(Wide a, Wide b, int shift) noexcept {
  // Pinned rows and columns of P and the sparse F make zero operands common.
  if (a == 0 || b == 0) return 0;
  const bool negative = (a < 0) != (b < 0);
  const std::uint64_t ua =
      a < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(a) : static_cast<std::uint64_t>(a);
  const std::uint64_t ub =
      b < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(b) : static_cast<std::uint64_t>(b);
  std::uint64_t hi = 0, lo = 0;
  if (((ua | ub) >> 32) == 0) {
    lo = ua * ub;  // both below 2^32: one 64-bit product is exact
  } else {
    const ebike::fixed::detail::U128 p = ebike::fixed::detail::mul_wide(ua, ub);
    hi = p.hi;
    lo = p.lo;
  }
  std::uint64_t r = 0;
  if (shift <= 0) {
    const int left = -shift;
    if (hi != 0 || left >= 63 || lo > (static_cast<std::uint64_t>(kMax) >> left)) {
      r = static_cast<std::uint64_t>(kMax);
    } else {
      r = lo << left;
    }
  } else if (shift >= 127) {
    r = 0;
  } else {
    // Round half away from zero on the magnitude: add 2^(shift-1) with carry.
    if (shift - 1 < 64) {
      const std::uint64_t half = std::uint64_t{1} << (shift - 1);
      const std::uint64_t s = lo + half;
      hi += s < lo ? 1U : 0U;
      lo = s;
    } else {
      hi += std::uint64_t{1} << (shift - 65);
    }
    std::uint64_t rhi = 0, rlo = 0;
    if (shift < 64) {
      rhi = hi >> shift;
      rlo = (lo >> shift) | (hi << (64 - shift));
    } else {
      rlo = hi >> (shift - 64);
    }
    r = (rhi != 0 || rlo > static_cast<std::uint64_t>(kMax)) ? static_cast<std::uint64_t>(kMax)
                                                             : rlo;
  }
  const auto s = static_cast<Wide>(r);
  return negative ? -s : s;
}

}  // namespace

Wide mul(Wide a, Wide b) noexcept { return mul_shift_inline(a, b, kStateFrac); }

namespace detail {

Wide mul_shift(Wide a, Wide b, int shift) noexcept { return mul_shift_inline(a, b, shift); }

Wide counts_to_rad(Wide counts) noexcept { return mul_shift(counts, kTwoPiQ60, 60); }

BinaryAngle rad_to_angle(Wide rad) noexcept {
  // counts = rad / (2 pi) with rad in Q31.32; the low 32 bits are the angle modulo one turn
  // (two's complement makes this right for negative angles too).
  const Wide counts = mul_shift(rad, kInvTwoPiQ63, 63);
  return BinaryAngle::from_raw(static_cast<std::uint32_t>(static_cast<std::uint64_t>(counts)));
}

Wide wrap_pi(Wide rad) noexcept {
  if (rad >= -kPi && rad <= kPi) return rad;
  const Wide counts = mul_shift(rad, kInvTwoPiQ63, 63);
  const Wide turns = (counts + (Wide{1} << 31)) >> 32;  // nearest whole turn (|turns| < 2^29)
  return sub(rad, counts_to_rad(turns * (Wide{1} << 32)));
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Filter

Ekf::Ekf(const EkfConstants& constants) noexcept : k_(constants) { reset(); }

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
  initialised_ = false;
  mode_ = EstimatorMode::kStandstill;
}

Wide Ekf::crank_angle() const noexcept {
  return add(mul(k_.gs, x_[kThetaSun]), mul(k_.gc, x_[kThetaCarrier]));
}

Wide Ekf::cyclist_torque() const noexcept {
  const BinaryAngle a = detail::rad_to_angle(crank_angle());
  const BinaryAngle c = a + a + detail::rad_to_angle(x_[kCycPhase]);
  const Wide shape = (q32(sin(c)) + kOne) / 2;  // 0.5 sin + 0.5, exact (low bits are zero)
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

void Ekf::set_mode(EstimatorMode mode) noexcept {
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
}

// T_off' = T_cyc(x), P' = J P J^T with row 4 of J = g (float twin). In the scaled domain
// row~_j = sum_k g_k 2^(c_4 - c_k) P~_kj and P~'_44 = sum_k g_k 2^(c_4 - c_k) row~_k.
void Ekf::fold_sine_into_offset() noexcept {
  const BinaryAngle a = detail::rad_to_angle(crank_angle());
  const BinaryAngle c = a + a + detail::rad_to_angle(x_[kCycPhase]);
  const Wide sin_c = q32(sin(c)), cos_c = q32(cos(c));
  const Wide dt_dcrank = mul(x_[kCycMax], cos_c);
  EkfVector& g = u_;  // scratch (never nested in update_scalar)
  g.fill(0);
  g[kThetaSun] = mul(dt_dcrank, k_.gs);
  g[kThetaCarrier] = mul(dt_dcrank, k_.gc);
  g[kCycOffset] = kOne;
  g[kCycMax] = (sin_c + kOne) / 2;
  g[kCycPhase] = mul_shift_inline(x_[kCycMax], cos_c, kStateFrac + 1);
  x_[kCycOffset] = cyclist_torque();
  const int c4 = kCovScale[kCycOffset];
  EkfVector& row = kg_;
  row.fill(0);
  for (std::size_t j = 0; j < kEkfStates; ++j)
    for (std::size_t k = 0; k < kEkfStates; ++k)
      if (g[k] != 0)
        row[j] = add(row[j], mul_shift_inline(g[k], p_[k][j], kStateFrac - (c4 - kCovScale[k])));
  Wide diag = 0;
  for (std::size_t k = 0; k < kEkfStates; ++k)
    if (g[k] != 0)
      diag = add(diag, mul_shift_inline(g[k], row[k], kStateFrac - (c4 - kCovScale[k])));
  for (std::size_t j = 0; j < kEkfStates; ++j) {
    p_[kCycOffset][j] = row[j];
    p_[j][kCycOffset] = row[j];
  }
  p_[kCycOffset][kCycOffset] = diag;
}

void Ekf::update_modes(Wide h) noexcept {
  const Wide v = abs_w(mul(x_[kOmegaCarrier], k_.wheel_radius_m));
  const Wide torque_nm = cyclist_torque();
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
    set_mode(next);
  }
}

void Ekf::initialise(Wide crank_rad, Wide mg1_rad, const Measurement& m, bool mg2_ok) noexcept {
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

// Explicit Euler (sec. 3.2.3): F = I + hA, x+ = x + h f(x), P+ = F P F^T + Q h. In the scaled
// domain F~_ik = F_ik 2^(c_i - c_k), so each product is one mul_shift by 32 - (c_i - c_k).
void Ekf::predict(Wide h) noexcept {
  // Model (float ekf_model, drivetrain.hpp).
  const BinaryAngle ca = detail::rad_to_angle(crank_angle());
  const BinaryAngle c = ca + ca + detail::rad_to_angle(x_[kCycPhase]);
  const Wide sin_c = q32(sin(c)), cos_c = q32(cos(c));
  const BinaryAngle ga = detail::rad_to_angle(x_[kGradient]);
  const Wide sin_a = q32(sin(ga)), cos_a = q32(cos(ga));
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

  // Rows 2, 3 of A.
  const Wide dt_dcrank = mul(x_[kCycMax], cos_c);
  EkfVector& dtcyc = z_;  // scratch (predict never runs inside an update)
  dtcyc.fill(0);
  dtcyc[kThetaSun] = mul(dt_dcrank, k_.gs);
  dtcyc[kThetaCarrier] = mul(dt_dcrank, k_.gc);
  dtcyc[kCycOffset] = kOne;
  dtcyc[kCycMax] = shape;
  dtcyc[kCycPhase] = mul_shift_inline(x_[kCycMax], cos_c, kStateFrac + 1);
  std::array<EkfVector, 4>& f = f_;  // F[0:4, 0:10], Q31.32 (member scratch: stack budget)
  for (EkfVector& row : f) row.fill(0);
  f[0][kThetaSun] = kOne;
  f[0][kOmegaSun] = h;
  f[1][kThetaCarrier] = kOne;
  f[1][kOmegaCarrier] = h;
  for (std::size_t j = 0; j < kEkfStates; ++j) {
    Wide dqs = mul(k_.gs, dtcyc[j]);
    Wide dqc = mul(k_.gc, dtcyc[j]);
    if (j == kTorqueMg1) dqs = add(dqs, k_.inv_kms);
    if (j == kTorqueMg2) dqc = add(dqc, kOne);
    if (j == kOmegaCarrier) dqc = sub(dqc, dload_dw);
    if (j == kGradient) dqc = sub(dqc, dload_da);
    f[2][j] = mul(h, add(mul(k_.i11, dqs), mul(k_.i12, dqc)));
    f[3][j] = mul(h, add(mul(k_.i12, dqs), mul(k_.i22, dqc)));
  }
  f[2][kOmegaSun] = add(f[2][kOmegaSun], kOne);
  f[3][kOmegaCarrier] = add(f[3][kOmegaCarrier], kOne);

  // x+ = x + h f(x), all increments from the old state.
  const Wide d0 = mul(h, x_[kOmegaSun]), d1 = mul(h, x_[kOmegaCarrier]);
  const Wide d2 = mul(h, f2), d3 = mul(h, f3);
  x_[kThetaSun] = add(x_[kThetaSun], d0);
  x_[kThetaCarrier] = add(x_[kThetaCarrier], d1);
  x_[kOmegaSun] = add(x_[kOmegaSun], d2);
  x_[kOmegaCarrier] = add(x_[kOmegaCarrier], d3);

  // T~ = F~[0:4, :] P~.
  std::array<EkfVector, 4>& t = t_;
  for (EkfVector& row : t) row.fill(0);
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t k = 0; k < kEkfStates; ++k) {
      const Wide fik = f[i][k];
      if (fik == 0) continue;
      const int shift = kStateFrac - (kCovScale[i] - kCovScale[k]);
      for (std::size_t j = 0; j < kEkfStates; ++j)
        t[i][j] = add(t[i][j], mul_shift_inline(fik, p_[k][j], shift));
    }
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 4; j < kEkfStates; ++j) {
      p_[i][j] = t[i][j];
      p_[j][i] = t[i][j];
    }
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = i; j < 4; ++j) {
      Wide acc = 0;
      for (std::size_t k = 0; k < kEkfStates; ++k) {
        if (f[j][k] == 0) continue;
        acc = add(acc,
                  mul_shift_inline(t[i][k], f[j][k], kStateFrac - (kCovScale[j] - kCovScale[k])));
      }
      p_[i][j] = acc;
      p_[j][i] = acc;
    }
  for (std::size_t i = 0; i < kEkfStates; ++i)
    if (active_[i] || i < 4) p_[i][i] = add(p_[i][i], mul(k_.process_density[i], h));
}

// Scalar Joseph update (float update_scalar), scaled: u~_i = u_i 2^(c_i + c_y),
// s~ = s 2^(2 c_y), k~_i = u~_i / s~ = k_i 2^(c_i - c_y); then P~_ij -= k~_i z~_j + u~_i k~_j
// has the same form as the float P_ij -= k_i z_j + u_i k_j.
void Ekf::update_scalar(std::size_t channel, Wide innovation, const std::array<Wide, 2>& hrow,
                        const std::array<std::size_t, 2>& hcol, std::uint32_t& faults,
                        Wide extra_variance) noexcept {
  const int cy = kChannelScale[channel];
  const std::array<int, 2> hs{kStateFrac - (cy - kCovScale[hcol[0]]),
                              kStateFrac - (cy - kCovScale[hcol[1]])};
  EkfVector& u = u_;
  for (std::size_t i = 0; i < kEkfStates; ++i)
    u[i] = add(mul_shift_inline(hrow[0], p_[i][hcol[0]], hs[0]),
               mul_shift_inline(hrow[1], p_[i][hcol[1]], hs[1]));
  const Wide s = add(add(mul_shift_inline(hrow[0], u[hcol[0]], hs[0]),
                         mul_shift_inline(hrow[1], u[hcol[1]], hs[1])),
                     add(k_.measurement_variance[channel], extra_variance));
  if (s <= 0) {
    faults |= ekf_fault::kNonFiniteMeasurement;
    return;
  }
  // 1 / s~ = inv 2^(n - 94) to 32 significant bits: s~ 2^n in [2^62, 2^63).
  const int n = std::countl_zero(static_cast<std::uint64_t>(s)) - 1;
  const std::uint64_t s_hi = (static_cast<std::uint64_t>(s) << n) >> 31;  // [2^31, 2^32)
  const auto inv = static_cast<Wide>(((std::uint64_t{1} << 63) + s_hi / 2) / s_hi);
  // nis = nu^2 2^(2 c_y) / s~, Q31.32.
  const Wide nis =
      mul_shift_inline(mul_shift_inline(innovation, inv, 32), innovation, 94 - 2 * cy - n);
  nis_[channel] = nis;
  if (!(nis <= k_.gate_nis)) {
    ++rejects_[channel];
    faults |= ekf_fault::kGated;
    if (rejects_[channel] < k_.resync_after_rejects) return;
    faults |= ekf_fault::kResync;
  }
  rejects_[channel] = 0;
  EkfVector& kg = kg_;  // k~, Q23.40
  for (std::size_t i = 0; i < kEkfStates; ++i)
    kg[i] = active_[i] ? mul_shift_inline(u[i], inv, 94 - kGainFrac - n) : 0;
  for (std::size_t i = 0; i < kEkfStates; ++i)
    x_[i] = add(x_[i], mul_shift_inline(kg[i], innovation, kGainFrac - (cy - kCovScale[i])));
  // z = u - s k: zero in exact arithmetic on an active state, but kept as computed: with it the
  // Joseph form is insensitive to first order to the 32-bit reciprocal's error in k (setting it
  // to 0 raised the fixed-float difference 12x in the steady-ride test).
  EkfVector& z = z_;
  for (std::size_t j = 0; j < kEkfStates; ++j)
    z[j] = sub(u[j], mul_shift_inline(s, kg[j], kGainFrac));
  for (std::size_t i = 0; i < kEkfStates; ++i)
    for (std::size_t j = i; j < kEkfStates; ++j) {
      const Wide d =
          add(mul_shift_inline(kg[i], z[j], kGainFrac), mul_shift_inline(u[i], kg[j], kGainFrac));
      p_[i][j] = sub(p_[i][j], d);
      p_[j][i] = p_[i][j];
    }
}

void Ekf::condition(std::uint32_t& faults) noexcept {
  x_[kCycPhase] = detail::wrap_pi(x_[kCycPhase]);
  for (std::size_t i = 0; i < kEkfStates; ++i) {
    const Wide lim = k_.state_limit[i];
    if (abs_w(x_[i]) > lim) {
      x_[i] = clamp_abs(x_[i], lim);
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
        p_[i][j] = mul_shift_inline(p_[i][j], c, 31);
        p_[j][i] = mul_shift_inline(p_[j][i], c, 31);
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
  e.cyclist_torque_nm = to_q<Torque>(cyclist_torque());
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
  const bool crank_ok = (invalid_channels & ekf_invalid::kCrankAngle) == 0;
  const bool mg1_angle_ok = (invalid_channels & ekf_invalid::kMg1Angle) == 0;
  const bool mg1_speed_ok = (invalid_channels & ekf_invalid::kMg1Speed) == 0;
  const bool mg1_torque_ok = (invalid_channels & ekf_invalid::kMg1Torque) == 0;
  const bool mg2_ok = (invalid_channels & ekf_invalid::kMg2Torque) == 0;
  if (crank_ok) {
    update_scalar(0, detail::wrap_pi(sub(crank_u, crank_angle())), {k_.gs, k_.gc},
                  {kThetaSun, kThetaCarrier}, faults, 0);
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (mg1_angle_ok) {
    update_scalar(1, detail::wrap_pi(sub(mg1_u, mul(x_[kThetaSun], k_.inv_kms))), {k_.inv_kms, 0},
                  {kThetaSun, kThetaSun}, faults, 0);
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
    update_scalar(2, sub(Wide{m.mg1_speed_rad_s.raw()} << 13, mul(x_[kOmegaSun], k_.inv_kms)),
                  {k_.inv_kms, 0}, {kOmegaSun, kOmegaSun}, faults,
                  mul(low2, k_.low_speed_speed_variance));
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (mg1_torque_ok) {
    update_scalar(3, sub(Wide{m.mg1_torque_nm.raw()} << 9, x_[kTorqueMg1]), {kOne, 0},
                  {kTorqueMg1, kTorqueMg1}, faults, mul(low2, k_.low_speed_torque_variance));
  } else {
    faults |= ekf_fault::kNonFiniteMeasurement;
  }
  if (k_.mg2_fitted && m.mg2_valid) {
    if (mg2_ok) {
      update_scalar(4, sub(Wide{m.mg2_torque_nm.raw()} << 9, x_[kTorqueMg2]), {kOne, 0},
                    {kTorqueMg2, kTorqueMg2}, faults, 0);
    } else {
      faults |= ekf_fault::kNonFiniteMeasurement;
    }
  }
}

Estimate Ekf::step(const Measurement& m, std::uint32_t invalid_channels) noexcept {
  std::uint32_t faults = 0;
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

}  // namespace ebike::fixed::cvt
