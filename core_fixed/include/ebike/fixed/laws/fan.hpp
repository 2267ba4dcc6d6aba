// Fan 2010 (seed 003) ch. 4-5: the robust disturbance observer and the two repetitive
// controllers in fixed point; the twins of ebike/float/laws/fan.hpp, step by step.
//
// Conventions (signs, units, rates and the plant as in the float header)
// - Q formats: speed and acceleration Q8_23 (m/s, m/s²); the DOB's force filter Q8_23 (N,
//   ±256: rider + motor ≤ 200 N on any real ride); disturbance, RC forces and force sums Q16_15
//   (N); filter coefficients Q2_29 (DOB), Q1_30 (poles, q-filter taps, e^{−x} terms) or Q8_23
//   (the Tustin section of (20s + 1)/(0.1s + 1), whose n0 = 133.7); gains 1/b Q16_15 (N per m/s);
//   the driver input U Q8_23 (V). Every mul/div names its result and rounds once (≤ 0.5 LSB).
// - e^{−x} and 1 − e^{−x} (x ≤ 1) by a degree-9 series in Q1_30 (fan_detail::one_minus_exp_neg).
// - No floating point anywhere (core_fixed/src is cross-built with -mgeneral-regs-only).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "ebike/fixed/laws/common.hpp"
#include "ebike/fixed/q.hpp"

namespace ebike::fixed {

namespace fan_detail {

using Force = Q16_15;       // N
using FilterForce = Q8_23;  // N, the DOB's Q-filtered force
using Speed = Q8_23;        // m/s
using Coeff = Q2_29;        // DOB Q-filter increments
using Unit = Q1_30;         // poles, taps, e^{−x}
using Gain = Q16_15;        // N per m/s

inline constexpr std::size_t kAngleSectors = 32;
inline constexpr int kSectorShift = 27;
inline constexpr std::size_t kHistory = 64;
inline constexpr std::uint32_t kMaxWindowTicks = 4096;
inline constexpr Numerics::Duration kNominalSectorS{1.0L / 32.0L};
inline constexpr Numerics::Duration kMinSampleS{0.01L};
inline constexpr Numerics::Duration kMaxSampleS{0.5L};
inline constexpr Q8_23 kMinHarmonicRad{3.14159265358979323846L / 40.0L};
inline constexpr Q8_23 kMaxHarmonicRad{3.14159265358979323846L / 5.0L};
inline constexpr Q1_30 kBandPassGain{0.0025L};

// 1 − e^{−x} for x in [0, 1] (saturated there), Q1_30.
Unit one_minus_exp_neg(Unit x) noexcept;

struct QFilterCoeffs {
  Coeff c12{};
  Coeff g1{};
  Coeff c21{};
  Coeff c22{};
};
QFilterCoeffs q_filter_coeffs(Numerics::AngularSpeed bandwidth_rad_s,
                              Numerics::Duration dt_s) noexcept;

template <class Signal>
struct QFilter {
  Signal x1{};
  Signal x2{};
  void step(const QFilterCoeffs& c, Signal u) noexcept {
    const Signal err = u - x1;
    const Signal dx1 = mul<Signal>(c.c12, x2) + mul<Signal>(c.g1, err);
    const Signal dx2 = mul<Signal>(c.c21, err) - mul<Signal>(c.c22, x2);
    x1 += dx1;
    x2 += dx2;
  }
};

// y[n] = n0·x[n] + n1·x[n−1] − d1·y[n−1], coefficients in format C, signals in format S, evaluated
// as n0·(x[n] − x[n−1]) + (n0 + n1)·x[n−1] − d1·y[n−1]: for (20s + 1)/(0.1s + 1), n0 = 133.7 and
// n1 = −133 would each overflow Q8_23 on a 3 m/s input although their sum does not.
template <class C, class S>
struct Section {
  C n0{};
  C n_sum{};  // n0 + n1
  C d1{};
  S x_prev{};
  S y_prev{};
  S step(S x) noexcept {
    const S y = mul<S>(n0, x - x_prev) + mul<S>(n_sum, x_prev) - mul<S>(d1, y_prev);
    x_prev = x;
    y_prev = y;
    return y;
  }
};
// Tustin of (b1 s + b0)/(a1 s + a0) at the sample period; b and a as Q8_23 (integers in the callers,
// so exact), 2/T in Q8_23 (≤ 200 at T ≥ kMinSampleS), the products and sums Q16_15.
template <class C, class S>
Section<C, S> tustin(Q8_23 b1, Q8_23 b0, Q8_23 a1, Q8_23 a0, Numerics::Duration sample_s) noexcept {
  const Q8_23 k = div<Q8_23>(Q8_23::from_int(2), sample_s);
  const Force b0w = q_cast<Force>(b0);
  const Force a0w = q_cast<Force>(a0);
  const Force den = mul<Force>(a1, k) + a0w;
  Section<C, S> s;
  s.n0 = div<C>(mul<Force>(b1, k) + b0w, den);
  s.n_sum = div<C>(b0w + b0w, den);
  s.d1 = div<C>(a0w - mul<Force>(a1, k), den);
  return s;
}

}  // namespace fan_detail

class FanDob {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "dob";
  explicit FanDob(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

  [[nodiscard]] fan_detail::Force disturbance_estimate_n() const noexcept { return d_hat_n_; }
  [[nodiscard]] Q8_23 input_voltage_v() const noexcept { return input_v_; }

 private:
  law::AssistParams<Numerics> params_;
  law_detail::Output out_;
  Q8_23 thrust_per_nm_;  // 1/r_F
  Q1_30 volt_per_n_;     // 1/N_n
  Numerics::Duration dt_cached_s_{};
  bool has_coeffs_ = false;
  fan_detail::QFilterCoeffs coeffs_{};
  fan_detail::QFilter<fan_detail::Speed> speed_{};
  fan_detail::QFilter<fan_detail::FilterForce> force_{};
  fan_detail::FilterForce applied_force_n_{};
  fan_detail::Force d_hat_n_{};
  Q8_23 input_v_{};
};
static_assert(law::AssistLaw<FanDob>);

class FanRepetitiveTime {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "rc_time";
  explicit FanRepetitiveTime(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

 private:
  void sample(fan_detail::Speed speed_mps, Q8_23 force_n, Q8_23 cadence_rad_s,
              bool active) noexcept;
  void clear_loop() noexcept;

  law::AssistParams<Numerics> params_;
  law_detail::Output out_;
  Numerics::Duration sample_s_;
  fan_detail::Unit p_o_{};
  fan_detail::Gain inv_b_o_{};
  fan_detail::Force force_max_n_;
  fan_detail::Unit torque_per_n_;
  // The band-pass's high-frequency gain is 200 (a 5 m/s step reads 1000 m/s), so it runs in Q11_20;
  // K_rr (≈ 2.3e3 N per m/s at T_s = 0.05 s) multiplies e's resolution, so e is Q1_30 (bounded to
  // ±1 m/s), the internal-model update is summed exactly in 64 bits, and u is Q10_21.
  fan_detail::Section<Q8_23, Q<11, 20>> bpf1_{};
  fan_detail::Section<Q1_30, Q<11, 20>> bpf2_{};
  // The low-pass (5.20) has its pole at 0.995: it multiplies its roundings by 200, so its force
  // runs in Q8_23 (≤ 256 N) and the window sum is exact (64-bit raw).
  fan_detail::Section<Q1_30, Q8_23> lpf_{};
  Numerics::Duration window_s_{};
  std::int64_t force_sum_raw_ = 0;    // Q8_23 raw words
  std::int64_t cadence_sum_raw_ = 0;  // Q8_23 raw words: exact sum, rounded once at the mean
  std::uint32_t ticks_ = 0;
  Q1_30 e1_{}, e2_{};
  bool loop_running_ = false;
  bool primed_ = false;
  Q<10, 21> u1_{}, u2_{};
  fan_detail::Force force_n_{};
};
static_assert(law::AssistLaw<FanRepetitiveTime>);

class FanRepetitiveAngle {
 public:
  using numerics = Numerics;
  static constexpr std::string_view name = "rc_angle";
  explicit FanRepetitiveAngle(const law::AssistParams<Numerics>& params) noexcept;
  law::AssistCommand<Numerics> step(const law::AssistInput<Numerics>& in) noexcept;
  void reset(const law::AssistSeed<Numerics>& seed) noexcept;

 private:
  void sector_sample(fan_detail::Speed speed_mps, Numerics::Duration dt_sector_s) noexcept;
  void restart() noexcept;

  law::AssistParams<Numerics> params_;
  law_detail::Output out_;
  fan_detail::Unit alpha_per_s_;
  fan_detail::Unit p_n_{};
  fan_detail::Unit b_gain_n_{};
  fan_detail::Gain inv_b_c_{};
  fan_detail::Force force_max_n_;
  fan_detail::Unit torque_per_n_;
  // 1/b_c ≈ 3.6e3 N per m/s multiplies the resolution of e, so the high-pass runs in Q4_27 (speeds
  // ≤ 16 m/s) and e, A·e in Q1_30; the repetitive force (|u| ≤ 92 N) is Q8_23.
  std::array<Q8_23, fan_detail::kHistory> u_hist_{};
  std::array<Q1_30, fan_detail::kHistory> ae_hist_{};
  std::array<fan_detail::Force, fan_detail::kAngleSectors> box_{};
  std::array<Q<4, 27>, 4> hp_lp_{};
  fan_detail::Force box_sum_n_{};
  fan_detail::Force u_sum_n_{};
  std::uint32_t box_count_ = 0;
  std::uint32_t k_ = 0;
  Q1_30 e_prev_{};
  std::uint32_t sector_ = 0;
  bool has_sector_ = false;
  Numerics::Duration sector_time_s_{};
  fan_detail::Force sector_force_sum_n_{};
  std::uint32_t sector_ticks_ = 0;
  fan_detail::Force force_n_{};
};
static_assert(law::AssistLaw<FanRepetitiveAngle>);

}  // namespace ebike::fixed
