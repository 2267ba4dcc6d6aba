// Fan's DOB and repetitive controllers, fixed point; see ebike/fixed/laws/fan.hpp. The same
// algorithms as core_float/src/law_fan.cpp, step by step. No floating point.
#include "ebike/fixed/laws/fan.hpp"

#include "ebike/fixed/divide.hpp"
#include "ebike/fixed/trig.hpp"

namespace ebike::fixed {

namespace fan_detail {

namespace {
using Duration = Numerics::Duration;

// Eq (5.30) normalised to q(1) = 1 (see the float twin).
constexpr Unit kQTap0{2.181L / 5.5746L};
constexpr Unit kQTap1{0.6968L / 5.5746L};
constexpr Unit kQTap2{1.0L / 5.5746L};
constexpr Unit kHighPassCornerRad{0.35L};  // eq (5.31)
constexpr Q2_29 kRcPolePlacement{0.75L};
// 1 / (2π) for rad → turns.
constexpr Unit kInvTwoPi{1.0L / (2.0L * 3.14159265358979323846L)};
// 1/k for the series terms k = 2..9.
constexpr std::array<Unit, 10> kInverse{
    Unit{0.0L},        Unit{1.0L},        Unit{1.0L / 2.0L}, Unit{1.0L / 3.0L}, Unit{1.0L / 4.0L},
    Unit{1.0L / 5.0L}, Unit{1.0L / 6.0L}, Unit{1.0L / 7.0L}, Unit{1.0L / 8.0L}, Unit{1.0L / 9.0L}};

bool pedalling(const law::AssistParams<Numerics>& p, const law_detail::Input& in) noexcept {
  return law_detail::level_on(in.assist_level) && in.cadence_rad_s > p.cadence_threshold_rad_s;
}

Duration rc_sample_s(const law::AssistParams<Numerics>& p) noexcept {
  return clamp(p.fan_rc_sample_s, kMinSampleS, kMaxSampleS);
}

// Crank angle → sector, the top bits of the binary angle (the float twin bins the same counts).
std::uint32_t sector_of(BinaryAngle a) noexcept { return a.raw() >> kSectorShift; }
}  // namespace

Unit one_minus_exp_neg(Unit x) noexcept {
  // 1 − e^{−x} = x·(1 − x/2·(1 − x/3·(1 − … (1 − x/9)))): Horner, every term in [0, 1];
  // truncation x^10/10! ≤ 2.8e-7 at x = 1, 3e-37 at the 1e-3 of a tick.
  const Unit xs = clamp(x, Unit::zero(), Unit::one());
  Unit f = Unit::one();
  for (std::size_t k = 9; k >= 2; --k) {
    f = Unit::one() - mul<Unit>(mul<Unit>(xs, f), kInverse[k]);
  }
  return mul<Unit>(xs, f);
}

QFilterCoeffs q_filter_coeffs(Numerics::AngularSpeed bandwidth_rad_s,
                              Numerics::Duration dt_s) noexcept {
  // As the float twin: the step is limited to 1/w (w > 1 rad/s there, so 1/w fits Q0_31).
  const bool late = mul<Unit>(bandwidth_rad_s, dt_s) > Unit::one();
  const Numerics::Duration h = late ? reciprocal<Numerics::Duration>(bandwidth_rad_s) : dt_s;
  const Unit wh = min(mul<Unit>(bandwidth_rad_s, h), Unit::one());
  const Unit e = Unit::one() - one_minus_exp_neg(wh);
  const Q8_23 w2 = mul<Q8_23>(bandwidth_rad_s, bandwidth_rad_s);
  const Unit he = mul<Unit>(h, e);
  QFilterCoeffs c;
  c.c12 = q_cast<Coeff>(he);
  c.g1 = q_cast<Coeff>(Unit::one() - mul<Unit>(e, Unit::one() + wh));
  c.c21 = mul<Coeff>(w2, he);
  c.c22 = q_cast<Coeff>(Unit::one() - mul<Unit>(e, Unit::one() - wh));
  return c;
}

}  // namespace fan_detail

using fan_detail::Force;
using fan_detail::pedalling;
using fan_detail::Unit;

// ---------------------------------------------------------------------------------------------
// FanDob

FanDob::FanDob(const law::AssistParams<Numerics>& params) noexcept
    : params_(params),
      out_(params),
      thrust_per_nm_(div<Q8_23>(params.fan_thrust_per_volt_n_v, params.fan_motor_nm_per_v)),
      volt_per_n_(reciprocal<Q1_30>(params.fan_thrust_per_volt_n_v)) {}

law::AssistCommand<Numerics> FanDob::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = law_detail::sanitize(raw);
  if (!has_coeffs_ || in.dt_s != dt_cached_s_) {
    coeffs_ = fan_detail::q_filter_coeffs(params_.fan_dob_bandwidth_rad_s, in.dt_s);
    dt_cached_s_ = in.dt_s;
    has_coeffs_ = true;
  }
  const Q8_23 rider_n =
      mul<Q8_23>(params_.fan_rider_thrust_per_nm, max(Q8_23::zero(), in.pedal_torque_nm));
  speed_.step(coeffs_, in.wheel_speed_mps);
  force_.step(coeffs_, applied_force_n_ + rider_n);
  d_hat_n_ = mul<Force>(params_.fan_equiv_mass_kg, speed_.x2) +
             mul<Force>(params_.fan_damping_n_s_m, speed_.x1) - q_cast<Force>(force_.x1);
  input_v_ = pedalling(params_, in)
                 ? clamp(mul<Q8_23>(-d_hat_n_, volt_per_n_), Q8_23::zero(), params_.fan_input_max_v)
                 : Q8_23::zero();
  const auto cmd = out_.finish(mul<Q8_23>(input_v_, params_.fan_motor_nm_per_v), in.dt_s);
  applied_force_n_ = mul<Q8_23>(cmd.motor_torque_nm, thrust_per_nm_);
  return cmd;
}

void FanDob::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto in = law_detail::sanitize(seed.last_input);
  const Q8_23 force_n = mul<Q8_23>(
      law_detail::clamp_output(seed.last_command.motor_torque_nm, params_.rated_torque_nm),
      thrust_per_nm_);
  speed_.x1 = in.wheel_speed_mps;
  speed_.x2 = Q8_23::zero();
  force_.x1 = mul<Q8_23>(params_.fan_damping_n_s_m, in.wheel_speed_mps) + force_n;
  force_.x2 = Q8_23::zero();
  applied_force_n_ = force_n;
  d_hat_n_ = -q_cast<Force>(force_n);
  input_v_ = mul<Q8_23>(force_n, volt_per_n_);
  out_.start_handover(seed);
}

// ---------------------------------------------------------------------------------------------
// FanRepetitiveTime

FanRepetitiveTime::FanRepetitiveTime(const law::AssistParams<Numerics>& params) noexcept
    : params_(params),
      out_(params),
      sample_s_(fan_detail::rc_sample_s(params)),
      force_max_n_(mul<Force>(params.fan_input_max_v, params.fan_thrust_per_volt_n_v)),
      torque_per_n_(div<Unit>(params.fan_motor_nm_per_v, params.fan_thrust_per_volt_n_v)) {
  const Unit alpha = div<Unit>(params.fan_damping_n_s_m, params.fan_equiv_mass_kg);
  const Unit one_minus_p = fan_detail::one_minus_exp_neg(mul<Unit>(alpha, sample_s_));
  p_o_ = Unit::one() - one_minus_p;
  inv_b_o_ = div<fan_detail::Gain>(params.fan_damping_n_s_m, one_minus_p);
  // (20s + 1)/(0.1s + 1) = (200s + 10)/(s + 10) and 1/(0.05s + 1) = 20/(s + 20): integer
  // coefficients, exact in Q8_23 (0.1 and 0.05 are not).
  bpf1_ = fan_detail::tustin<Q8_23, Q<11, 20>>(Q8_23{200.0L}, Q8_23{10.0L}, Q8_23{1.0L},
                                               Q8_23{10.0L}, sample_s_);
  bpf2_ = fan_detail::tustin<Q1_30, Q<11, 20>>(Q8_23{0.0L}, Q8_23{20.0L}, Q8_23{1.0L}, Q8_23{20.0L},
                                               sample_s_);
  lpf_ = fan_detail::tustin<Q1_30, Q8_23>(Q8_23{0.0L}, Q8_23{1.0L}, Q8_23{10.0L}, Q8_23{1.0L},
                                          sample_s_);
}

void FanRepetitiveTime::clear_loop() noexcept {
  e1_ = e2_ = Unit::zero();
  u1_ = u2_ = Q<10, 21>::zero();
  loop_running_ = false;
}

void FanRepetitiveTime::sample(fan_detail::Speed speed_mps, Q8_23 force_n, Q8_23 cadence_rad_s,
                               bool active) noexcept {
  if (!primed_) {
    const auto v = q_cast<Q<11, 20>>(speed_mps);
    bpf1_.x_prev = bpf1_.y_prev = bpf2_.x_prev = bpf2_.y_prev = v;
    primed_ = true;
  }
  const Q8_23 dc_n = lpf_.step(force_n);
  using E = Unit;
  using U = Q<10, 21>;
  const Q<11, 20> band = bpf2_.step(bpf1_.step(q_cast<Q<11, 20>>(speed_mps)));
  // |e| ≤ 1 m/s (a band-passed speed error beyond any ride) bounds the accumulator below.
  const E e = clamp(-mul<E>(fan_detail::kBandPassGain, band), -E::one(), E::one());
  if (!active) {
    clear_loop();
    force_n_ = Force::zero();
    return;
  }
  const Q8_23 wh_half = mul<Q8_23>(cadence_rad_s, sample_s_);
  const Q8_23 wh =
      clamp(wh_half + wh_half, fan_detail::kMinHarmonicRad, fan_detail::kMaxHarmonicRad);
  // rad → binary angle: turns in Q0_31 (≤ 0.1), one turn = 2^32 counts = 2 × 2^31.
  const Q0_31 turns = mul<Q0_31>(wh, fan_detail::kInvTwoPi);
  const auto angle = BinaryAngle::from_raw(static_cast<std::uint32_t>(turns.raw()) << 1U);
  const Unit c = cos(angle);
  const Unit two_c = c + c;
  const Unit g = two_c - Unit::one();
  const fan_detail::Gain k_rr = mul<fan_detail::Gain>(g, inv_b_o_);
  const Q2_29 a = div<Q2_29>(fan_detail::kRcPolePlacement, g);
  if (!loop_running_) {
    e1_ = e2_ = e;
    const U u_lim = q_cast<U>(force_max_n_);
    const E e_a = mul<E>(Q2_29::one() - a, e);  // |1 − a| ≤ 0.25
    const U num = mul<U>(mul<U>(k_rr, e_a), Unit::one() - p_o_);
    u1_ = u2_ = clamp(div<U>(num, Unit::one() - c + (Unit::one() - c)), -u_lim, u_lim);
    loop_running_ = true;
  }
  const Q2_29 a_plus_p = a + q_cast<Q2_29>(p_o_);
  const Q2_29 a_times_p = mul<Q2_29>(a, p_o_);
  // K_rr·e(k) − K_rr(a + p_o)·e(k−1) + K_rr·a·p_o·e(k−2) + 2c·u(k−1) − u(k−2), summed exactly in
  // 64 bits at 2^-45 N (Q16_15 gain × Q1_30 error; |K| < 2^16 and |e| ≤ 1 keep each product below
  // 2^61), clamped, then rounded once to U: K_rr multiplies every rounding of e by 2.3e3.
  const fan_detail::Gain k1 = mul<fan_detail::Gain>(k_rr, a_plus_p);
  const fan_detail::Gain k2 = mul<fan_detail::Gain>(k_rr, a_times_p);
  constexpr std::int64_t kToAcc = std::int64_t{1} << 24;  // U (2^-21) → 2^-45
  const U im = mul<U>(two_c, u1_) - u2_;
  std::int64_t acc = std::int64_t{k_rr.raw()} * e.raw() - std::int64_t{k1.raw()} * e1_.raw() +
                     std::int64_t{k2.raw()} * e2_.raw() + std::int64_t{im.raw()} * kToAcc;
  const U u_max = q_cast<U>(force_max_n_);
  const std::int64_t lim = std::int64_t{u_max.raw()} * kToAcc;
  acc = acc > lim ? lim : (acc < -lim ? -lim : acc);
  const U u = U::from_raw(detail::rescale(acc, 24));
  u2_ = u1_;
  u1_ = u;
  e2_ = e1_;
  e1_ = e;
  force_n_ =
      clamp(mul<Force>(params_.fan_rc_assist_ratio, dc_n) + mul<Force>(params_.fan_rc_effort, u),
            Force::zero(), force_max_n_);
}

law::AssistCommand<Numerics> FanRepetitiveTime::step(
    const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = law_detail::sanitize(raw);
  const bool on = pedalling(params_, in);
  window_s_ += in.dt_s;
  force_sum_raw_ +=
      mul<Q8_23>(params_.fan_rider_thrust_per_nm, max(Q8_23::zero(), in.pedal_torque_nm)).raw();
  cadence_sum_raw_ += in.cadence_rad_s.raw();
  ++ticks_;
  if (window_s_ >= sample_s_ || ticks_ >= fan_detail::kMaxWindowTicks) {
    // Mean cadence rounded to nearest (ties away from zero), as the float mean before rounding.
    const auto t = static_cast<std::int64_t>(ticks_);
    const auto mean = [t](std::int64_t sum) {
      return Q8_23::from_raw((sum + (sum >= 0 ? t / 2 : -(t / 2))) / t);
    };
    sample(in.wheel_speed_mps, mean(force_sum_raw_), mean(cadence_sum_raw_), on);
    window_s_ = window_s_ >= sample_s_ ? window_s_ - sample_s_ : Numerics::Duration::zero();
    if (window_s_ >= sample_s_) window_s_ = Numerics::Duration::zero();
    force_sum_raw_ = 0;
    cadence_sum_raw_ = 0;
    ticks_ = 0;
  }
  return out_.finish(on ? mul<Q8_23>(force_n_, torque_per_n_) : Q8_23::zero(), in.dt_s);
}

void FanRepetitiveTime::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto in = law_detail::sanitize(seed.last_input);
  const auto v = q_cast<Q<11, 20>>(in.wheel_speed_mps);
  const Q8_23 f =
      mul<Q8_23>(params_.fan_rider_thrust_per_nm, max(Q8_23::zero(), in.pedal_torque_nm));
  bpf1_.x_prev = v;
  bpf1_.y_prev = v;
  bpf2_.x_prev = v;
  bpf2_.y_prev = v;
  lpf_.x_prev = f;
  lpf_.y_prev = f;
  primed_ = true;
  clear_loop();
  force_n_ = clamp(mul<Force>(params_.fan_rc_assist_ratio, f), Force::zero(), force_max_n_);
  window_s_ = Numerics::Duration::zero();
  force_sum_raw_ = 0;
  cadence_sum_raw_ = 0;
  ticks_ = 0;
  out_.start_handover(seed);
}

// ---------------------------------------------------------------------------------------------
// FanRepetitiveAngle

FanRepetitiveAngle::FanRepetitiveAngle(const law::AssistParams<Numerics>& params) noexcept
    : params_(params),
      out_(params),
      alpha_per_s_(div<Unit>(params.fan_damping_n_s_m, params.fan_equiv_mass_kg)),
      force_max_n_(mul<Force>(params.fan_input_max_v, params.fan_thrust_per_volt_n_v)),
      torque_per_n_(div<Unit>(params.fan_motor_nm_per_v, params.fan_thrust_per_volt_n_v)) {
  b_gain_n_ = fan_detail::one_minus_exp_neg(mul<Unit>(alpha_per_s_, fan_detail::kNominalSectorS));
  p_n_ = Unit::one() - b_gain_n_;
  inv_b_c_ = div<fan_detail::Gain>(params.fan_damping_n_s_m, b_gain_n_);
}

void FanRepetitiveAngle::restart() noexcept {
  u_hist_.fill(Q8_23::zero());
  ae_hist_.fill(Unit::zero());
  box_.fill(Force::zero());
  hp_lp_.fill(Q<4, 27>::zero());
  box_sum_n_ = Force::zero();
  u_sum_n_ = Force::zero();
  box_count_ = 0;
  k_ = 0;
  e_prev_ = Unit::zero();
  sector_time_s_ = Numerics::Duration::zero();
  sector_force_sum_n_ = Force::zero();
  sector_ticks_ = 0;
  force_n_ = Force::zero();
}

void FanRepetitiveAngle::sector_sample(fan_detail::Speed speed_mps,
                                       Numerics::Duration dt_sector_s) noexcept {
  using fan_detail::kAngleSectors;
  using fan_detail::kHistory;
  constexpr std::uint32_t kMask = kHistory - 1;
  constexpr auto kN = static_cast<std::uint32_t>(kAngleSectors);
  const Force sector_force_n =
      div<Force>(sector_force_sum_n_, Q16_15::from_int(static_cast<std::int64_t>(sector_ticks_)));
  const std::uint32_t slot = k_ % kN;
  box_sum_n_ += sector_force_n - box_[slot];
  box_[slot] = sector_force_n;
  if (box_count_ < kN) ++box_count_;
  const Force dc_n =
      div<Force>(box_sum_n_, Q16_15::from_int(static_cast<std::int64_t>(box_count_)));
  using Fine = Q<4, 27>;
  const Fine v = q_cast<Fine>(speed_mps);
  if (k_ == 0) {
    hp_lp_ = {v, Fine::zero(), Fine::zero(), Fine::zero()};
  }
  const Unit kh =
      fan_detail::one_minus_exp_neg(mul<Unit>(fan_detail::kHighPassCornerRad, dt_sector_s));
  Fine x = v;
  for (Fine& lp : hp_lp_) {
    lp += mul<Fine>(kh, x - lp);
    x -= lp;
  }
  const Unit e = -q_cast<Unit>(x);
  const Unit den = max(fan_detail::one_minus_exp_neg(mul<Unit>(alpha_per_s_, dt_sector_s)),
                       mul<Unit>(Unit{0.25L}, b_gain_n_));
  const Q8_23 gamma = div<Q8_23>(b_gain_n_, den);
  const Unit ae = e - mul<Unit>(p_n_, e_prev_);
  e_prev_ = e;
  const std::uint32_t k = k_;
  ae_hist_[k & kMask] = ae;
  const auto at = [k](const auto& h, std::uint32_t back, std::uint32_t ahead) {
    return h[(k - back + ahead) & kMask];
  };
  const Q8_23 uq = mul<Q8_23>(fan_detail::kQTap2, at(u_hist_, kN, 2) + at(u_hist_, kN + 2, 0)) +
                   mul<Q8_23>(fan_detail::kQTap1, at(u_hist_, kN, 1) + at(u_hist_, kN + 1, 0)) +
                   mul<Q8_23>(fan_detail::kQTap0, at(u_hist_, kN, 0));
  const Unit aq = mul<Unit>(fan_detail::kQTap2, at(ae_hist_, kN, 3) + at(ae_hist_, kN + 1, 0)) +
                  mul<Unit>(fan_detail::kQTap1, at(ae_hist_, kN, 2) + at(ae_hist_, kN, 0)) +
                  mul<Unit>(fan_detail::kQTap0, at(ae_hist_, kN, 1));
  const Q8_23 u_max = q_cast<Q8_23>(force_max_n_);
  const Q8_23 u_raw = clamp(uq + mul<Q8_23>(inv_b_c_, aq), -u_max, u_max);
  const Q8_23 u = u_raw - q_cast<Q8_23>(mul<Force>(Unit{1.0L / 32.0L}, u_sum_n_));
  u_sum_n_ += q_cast<Force>(u - u_hist_[(k - kN) & kMask]);
  u_hist_[k & kMask] = u;
  ++k_;
  if (k_ >= kHistory * kN) k_ = kHistory;
  force_n_ = clamp(mul<Force>(params_.fan_rc_assist_ratio, dc_n) +
                       mul<Force>(mul<Q8_23>(params_.fan_rc_effort, gamma), u),
                   Force::zero(), force_max_n_);
}

law::AssistCommand<Numerics> FanRepetitiveAngle::step(
    const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = law_detail::sanitize(raw);
  const bool on = pedalling(params_, in);
  sector_time_s_ += in.dt_s;
  sector_force_sum_n_ +=
      mul<Force>(params_.fan_rider_thrust_per_nm, max(Q8_23::zero(), in.pedal_torque_nm));
  if (sector_ticks_ < fan_detail::kMaxWindowTicks) ++sector_ticks_;
  const std::uint32_t sector = fan_detail::sector_of(in.crank_angle);
  if (!has_sector_) {
    has_sector_ = true;
    sector_ = sector;
    restart();
  } else if (sector != sector_) {
    const auto forward = static_cast<int>((sector - sector_) & (fan_detail::kAngleSectors - 1));
    if (forward >= 1 && forward <= 4 && on) {
      sector_sample(in.wheel_speed_mps, sector_time_s_);
      sector_time_s_ = Numerics::Duration::zero();
      sector_force_sum_n_ = Force::zero();
      sector_ticks_ = 0;
    } else {
      restart();
    }
    sector_ = sector;
  }
  if (sector_time_s_ > params_.standstill_timeout_s) restart();
  return out_.finish(on ? mul<Q8_23>(force_n_, torque_per_n_) : Q8_23::zero(), in.dt_s);
}

void FanRepetitiveAngle::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  restart();
  has_sector_ = false;
  out_.start_handover(seed);
}

}  // namespace ebike::fixed
