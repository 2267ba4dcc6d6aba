// Fan's DOB and repetitive controllers, float reference; see ebike/float/laws/fan.hpp.
#include <algorithm>
#include <cmath>

#include "ebike/float/laws/fan.hpp"

namespace ebike::flt {

namespace fan_detail {

namespace {
// Fan eq (5.30), normalised by the sum of its taps (5.5746) instead of the printed 5.574 so
// that q(1) = 1 exactly: the printed rounding gives q(1) = 1.0001, an internal-model pole
// outside the unit circle at DC.
constexpr double kQTap0 = 2.181 / 5.5746;
constexpr double kQTap1 = 0.6968 / 5.5746;
constexpr double kQTap2 = 1.0 / 5.5746;
constexpr double kHighPassCornerRad = 0.35;  // eq (5.31): (s/(s + 0.35))⁴
// Fan sec. 5.3: a = 0.75/(2cos ω_h − 1) places the poles of the loop without C_bpf at 0.5, 0.5.
constexpr double kRcPolePlacement = 0.75;

bool pedalling(const law::AssistParams<Numerics>& p, const law_detail::Input& in) noexcept {
  return law_detail::level_on(in.assist_level) && in.cadence_rad_s > p.cadence_threshold_rad_s;
}
}  // namespace

double one_minus_exp_neg(double x) noexcept { return -std::expm1(-x); }

QFilterCoeffs q_filter_coeffs(double bandwidth_rad_s, double dt_s) noexcept {
  // w·h ≤ 1: the fixed twin's series range (a tick is < 1 s, so only w > 1 rad/s reaches it).
  // The step itself is limited to 1/w, not only w·h: clamping w·h alone while c12 and c21 keep
  // the real h gives a matrix with det (w·h/e)² > 1 once w·h > e, an unstable filter. An
  // exact ZOH over the shorter step stays stable; the observer then lags a late tick.
  const double h = bandwidth_rad_s * dt_s > 1.0 ? 1.0 / bandwidth_rad_s : dt_s;
  const double wh = std::min(bandwidth_rad_s * h, 1.0);
  const double e = std::exp(-wh);
  QFilterCoeffs c;
  c.c12 = h * e;
  c.g1 = 1.0 - e * (1.0 + wh);
  c.c21 = bandwidth_rad_s * bandwidth_rad_s * h * e;
  c.c22 = 1.0 - e * (1.0 - wh);
  return c;
}

void QFilter::step(const QFilterCoeffs& c, double u) noexcept {
  const double err = u - x1;
  const double dx1 = c.c12 * x2 + c.g1 * err;
  const double dx2 = c.c21 * err - c.c22 * x2;
  x1 += dx1;
  x2 += dx2;
}

double Section::step(double x) noexcept {
  const double y = n0 * (x - x_prev) + n_sum * x_prev - d1 * y_prev;
  x_prev = x;
  y_prev = y;
  return y;
}

Section tustin(double b1, double b0, double a1, double a0, double sample_s) noexcept {
  // s = (2/T)(1 − q⁻¹)/(1 + q⁻¹): keeps the filter stable and its frequency shape up to
  // Nyquist (10 Hz at T_s = 0.05 s, above every pole of (5.19)-(5.20)).
  const double k = 2.0 / sample_s;
  const double den = a1 * k + a0;
  Section s;
  s.n0 = (b1 * k + b0) / den;
  s.n_sum = 2.0 * b0 / den;
  s.d1 = (a0 - a1 * k) / den;
  return s;
}

}  // namespace fan_detail

using fan_detail::pedalling;

// ---------------------------------------------------------------------------------------------
// FanDob

FanDob::FanDob(const law::AssistParams<Numerics>& params) noexcept
    : params_(params),
      out_(params),
      thrust_per_nm_(params.fan_thrust_per_volt_n_v / params.fan_motor_nm_per_v),
      volt_per_n_(1.0 / params.fan_thrust_per_volt_n_v) {}

law::AssistCommand<Numerics> FanDob::step(const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = law_detail::sanitize(raw);
  if (in.dt_s != dt_cached_s_) {
    coeffs_ = fan_detail::q_filter_coeffs(params_.fan_dob_bandwidth_rad_s, in.dt_s);
    dt_cached_s_ = in.dt_s;
  }
  const double rider_n = params_.fan_rider_thrust_per_nm * std::max(0.0, in.pedal_torque_nm);
  // Fig. 4.3: z = P_n⁻¹·v through Q, i.e. M_eq·(Q s v) + B_v·(Q v); the applied motor force
  // (saturation model, Fig. 4.10) and the measured rider force through the same Q.
  speed_.step(coeffs_, in.wheel_speed_mps);
  force_.step(coeffs_, applied_force_n_ + rider_n);
  d_hat_n_ =
      params_.fan_equiv_mass_kg * speed_.x2 + params_.fan_damping_n_s_m * speed_.x1 - force_.x1;
  input_v_ = pedalling(params_, in)
                 ? std::clamp(-d_hat_n_ * volt_per_n_, 0.0, params_.fan_input_max_v)
                 : 0.0;
  const auto cmd = out_.finish(input_v_ * params_.fan_motor_nm_per_v, in.dt_s);
  applied_force_n_ = cmd.motor_torque_nm * thrust_per_nm_;
  return cmd;
}

void FanDob::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto in = law_detail::sanitize(seed.last_input);
  const double force_n =
      law_detail::clamp_output(seed.last_command.motor_torque_nm, params_.rated_torque_nm) *
      thrust_per_nm_;
  speed_ = {in.wheel_speed_mps, 0.0};
  force_ = {params_.fan_damping_n_s_m * in.wheel_speed_mps + force_n, 0.0};
  applied_force_n_ = force_n;
  d_hat_n_ = -force_n;
  input_v_ = force_n * volt_per_n_;
  out_.start_handover(seed);
}

// ---------------------------------------------------------------------------------------------
// FanRepetitiveTime

namespace {
double rc_sample_s(const law::AssistParams<Numerics>& p) noexcept {
  return std::clamp(p.fan_rc_sample_s, fan_detail::kMinSampleS, fan_detail::kMaxSampleS);
}
// Q0_31 counts of a duration in [0, 1), rounded as the host conversion rounds (fixed/host_convert.hpp).
std::int64_t duration_counts(double s) noexcept { return std::llround(s * 2147483648.0); }
}  // namespace

FanRepetitiveTime::FanRepetitiveTime(const law::AssistParams<Numerics>& params) noexcept
    : params_(params),
      out_(params),
      force_max_n_(params.fan_input_max_v * params.fan_thrust_per_volt_n_v),
      torque_per_n_(params.fan_motor_nm_per_v / params.fan_thrust_per_volt_n_v),
      sample_counts_(duration_counts(rc_sample_s(params))) {
  const double ts = rc_sample_s(params);
  // ZOH of P(s) = 1/(M_eq s + B_v) at T_s (sec. 5.3): p_o = e^{−(B_v/M_eq)T_s},
  // b_o = (1 − p_o)/B_v.
  const double one_minus_p =
      fan_detail::one_minus_exp_neg(params.fan_damping_n_s_m / params.fan_equiv_mass_kg * ts);
  p_o_ = 1.0 - one_minus_p;
  inv_b_o_ = params.fan_damping_n_s_m / one_minus_p;
  // Eq (5.19) as 0.0025 × (20s + 1)/(0.1s + 1) × 1/(0.05s + 1); eq (5.20) 1/(10s + 1).
  // Written (200s + 10)/(s + 10) and 20/(s + 20): the fixed twin's exact integer coefficients.
  bpf1_ = fan_detail::tustin(200.0, 10.0, 1.0, 10.0, ts);
  bpf2_ = fan_detail::tustin(0.0, 20.0, 1.0, 20.0, ts);
  lpf_ = fan_detail::tustin(0.0, 1.0, 10.0, 1.0, ts);
}

void FanRepetitiveTime::clear_loop() noexcept {
  e1_ = e2_ = u1_ = u2_ = 0.0;
  loop_running_ = false;
}

void FanRepetitiveTime::sample(double speed_mps, double force_n, double cadence_rad_s,
                               bool active) noexcept {
  const double ts = rc_sample_s(params_);
  if (!primed_) {
    // A law started mid-ride sees the current speed as steady, not as a step from 0; the DC
    // assist's low-pass still starts from zero assist.
    bpf1_.x_prev = bpf1_.y_prev = bpf2_.x_prev = bpf2_.y_prev = speed_mps;
    primed_ = true;
  }
  const double dc_n = lpf_.step(force_n);
  // |e| ≤ 1 m/s: a band-passed speed error beyond any ride (the fixed twin's accumulator bound).
  const double e =
      std::clamp(-fan_detail::kBandPassGain * bpf2_.step(bpf1_.step(speed_mps)), -1.0, 1.0);
  if (!active) {
    clear_loop();
    force_n_ = 0.0;
    return;
  }
  // ω_h = 2 × pedalling frequency in rad/sample, kept in the range the design was checked on.
  harmonic_rad_ = std::clamp(2.0 * cadence_rad_s * ts, fan_detail::kMinHarmonicRad,
                             fan_detail::kMaxHarmonicRad);
  const double c = std::cos(harmonic_rad_);
  const double g = 2.0 * c - 1.0;  // ≥ 2cos(π/5) − 1 = 0.618
  const double k_rr = g * inv_b_o_;
  const double a = fan_detail::kRcPolePlacement / g;
  if (!loop_running_) {
    // Start in the steady state of the current e (e carries the 0.0025 DC gain of (5.19) times v):
    // u = C_R(1)·e = K_rr(1 − a)(1 − p_o)/(2 − 2c)·e, so that switching on does not kick.
    e1_ = e2_ = e;
    u1_ = u2_ = std::clamp(k_rr * (1.0 - a) * (1.0 - p_o_) * e / (2.0 - 2.0 * c), -force_max_n_,
                           force_max_n_);
    loop_running_ = true;
  }
  // Eq (5.21): (1 − 2c q⁻¹ + q⁻²) u = K_rr (1 − a q⁻¹)(1 − p_o q⁻¹) e.
  double u = 2.0 * c * u1_ - u2_ + k_rr * (e - (a + p_o_) * e1_ + (a * p_o_) * e2_);
  u = std::clamp(u, -force_max_n_, force_max_n_);  // bounds the internal model's memory
  u2_ = u1_;
  u1_ = u;
  e2_ = e1_;
  e1_ = e;
  force_n_ =
      std::clamp(params_.fan_rc_assist_ratio * dc_n + params_.fan_rc_effort * u, 0.0, force_max_n_);
}

law::AssistCommand<Numerics> FanRepetitiveTime::step(
    const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = law_detail::sanitize(raw);
  const bool on = pedalling(params_, in);
  window_counts_ += duration_counts(in.dt_s);
  force_sum_n_ += params_.fan_rider_thrust_per_nm * std::max(0.0, in.pedal_torque_nm);
  cadence_sum_ += in.cadence_rad_s;
  ++ticks_;
  if (window_counts_ >= sample_counts_ || ticks_ >= fan_detail::kMaxWindowTicks) {
    const double n = static_cast<double>(ticks_);
    sample(in.wheel_speed_mps, force_sum_n_ / n, cadence_sum_ / n, on);
    window_counts_ = window_counts_ >= sample_counts_ ? window_counts_ - sample_counts_ : 0;
    if (window_counts_ >= sample_counts_) window_counts_ = 0;
    force_sum_n_ = 0.0;
    cadence_sum_ = 0.0;
    ticks_ = 0;
  }
  return out_.finish(on ? force_n_ * torque_per_n_ : 0.0, in.dt_s);
}

void FanRepetitiveTime::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  const auto in = law_detail::sanitize(seed.last_input);
  // Filters start in the steady state of the seed's speed and rider force.
  const double v = in.wheel_speed_mps;
  const double f = params_.fan_rider_thrust_per_nm * std::max(0.0, in.pedal_torque_nm);
  bpf1_.x_prev = v;  // both sections have unit DC gain
  bpf1_.y_prev = v;
  bpf2_.x_prev = v;
  bpf2_.y_prev = v;
  lpf_.x_prev = f;
  lpf_.y_prev = f;
  primed_ = true;
  clear_loop();
  force_n_ = std::clamp(params_.fan_rc_assist_ratio * f, 0.0, force_max_n_);
  window_counts_ = 0;
  force_sum_n_ = 0.0;
  cadence_sum_ = 0.0;
  ticks_ = 0;
  out_.start_handover(seed);
}

// ---------------------------------------------------------------------------------------------
// FanRepetitiveAngle

FanRepetitiveAngle::FanRepetitiveAngle(const law::AssistParams<Numerics>& params) noexcept
    : params_(params),
      out_(params),
      alpha_per_s_(params.fan_damping_n_s_m / params.fan_equiv_mass_kg),
      p_n_(0.0),
      b_gain_n_(0.0),
      inv_b_c_(0.0),
      force_max_n_(params.fan_input_max_v * params.fan_thrust_per_volt_n_v),
      torque_per_n_(params.fan_motor_nm_per_v / params.fan_thrust_per_volt_n_v) {
  // Eq (5.23)-(5.24) at the nominal sector time: p_n = e^{−αΔt_n}, b_c = (1 − p_n)/B_v.
  b_gain_n_ = fan_detail::one_minus_exp_neg(alpha_per_s_ * fan_detail::kNominalSectorS);
  p_n_ = 1.0 - b_gain_n_;
  inv_b_c_ = params.fan_damping_n_s_m / b_gain_n_;
}

void FanRepetitiveAngle::restart() noexcept {
  u_hist_.fill(0.0);
  ae_hist_.fill(0.0);
  box_.fill(0.0);
  hp_lp_.fill(0.0);
  box_sum_n_ = 0.0;
  u_sum_n_ = 0.0;
  box_count_ = 0;
  k_ = 0;
  e_prev_ = 0.0;
  sector_time_s_ = 0.0;
  sector_force_sum_n_ = 0.0;
  sector_ticks_ = 0;
  force_n_ = 0.0;
}

void FanRepetitiveAngle::sector_sample(double speed_mps, double dt_sector_s) noexcept {
  using fan_detail::kAngleSectors;
  using fan_detail::kHistory;
  constexpr std::uint32_t kMask = kHistory - 1;
  constexpr auto kN = static_cast<std::uint32_t>(kAngleSectors);
  // Box-car DC (eq 5.10) over the last turn: the mean of the sector means.
  const double sector_force_n = sector_force_sum_n_ / static_cast<double>(sector_ticks_);
  const std::uint32_t slot = k_ % kN;
  box_sum_n_ += sector_force_n - box_[slot];
  box_[slot] = sector_force_n;
  if (box_count_ < kN) ++box_count_;
  const double dc_n = box_sum_n_ / static_cast<double>(box_count_);
  // Eq (5.31): four first-order high-passes, each an exact ZOH step over this sector's time.
  if (k_ == 0) {
    hp_lp_ = {speed_mps, 0.0, 0.0, 0.0};  // start in the steady state of the current speed
  }
  const double kh = fan_detail::one_minus_exp_neg(fan_detail::kHighPassCornerRad * dt_sector_s);
  double x = speed_mps;
  for (double& lp : hp_lp_) {
    lp += kh * (x - lp);
    x -= lp;
  }
  const double e = -x;
  // Eq (5.27), bounded to 4 (sectors 4× shorter than nominal: beyond 240 rpm).
  const double gamma =
      b_gain_n_ /
      std::max(fan_detail::one_minus_exp_neg(alpha_per_s_ * dt_sector_s), 0.25 * b_gain_n_);
  // Eq (5.14) with d = 1, B^u = 1, b = 1, k_r = 1 and the zero-phase q-filter (5.30).
  const double ae = e - p_n_ * e_prev_;
  e_prev_ = e;
  const std::uint32_t k = k_;
  ae_hist_[k & kMask] = ae;
  const auto at = [k](const std::array<double, kHistory>& h, std::uint32_t back,
                      std::uint32_t ahead) { return h[(k - back + ahead) & kMask]; };
  const double uq = fan_detail::kQTap2 * (at(u_hist_, kN, 2) + at(u_hist_, kN + 2, 0)) +
                    fan_detail::kQTap1 * (at(u_hist_, kN, 1) + at(u_hist_, kN + 1, 0)) +
                    fan_detail::kQTap0 * at(u_hist_, kN, 0);
  const double aq = fan_detail::kQTap2 * (at(ae_hist_, kN, 3) + at(ae_hist_, kN + 1, 0)) +
                    fan_detail::kQTap1 * (at(ae_hist_, kN, 2) + at(ae_hist_, kN, 0)) +
                    fan_detail::kQTap0 * at(ae_hist_, kN, 1);
  // The memory has a pole at DC (q(1) = 1) that the high-passed e cannot see: the mean of the last
  // turn is taken out, so the repetitive part stays zero-mean and the box-car alone sets the DC.
  const double u_raw = std::clamp(uq + inv_b_c_ * aq, -force_max_n_, force_max_n_);
  const double u = u_raw - u_sum_n_ * (1.0 / static_cast<double>(kN));
  u_sum_n_ += u - u_hist_[(k - kN) & kMask];
  u_hist_[k & kMask] = u;
  ++k_;
  if (k_ >= kHistory * kN) k_ = kHistory;  // keeps k_ > 0 and every index mod kHistory, kN
  force_n_ = std::clamp(params_.fan_rc_assist_ratio * dc_n + params_.fan_rc_effort * gamma * u, 0.0,
                        force_max_n_);
}

law::AssistCommand<Numerics> FanRepetitiveAngle::step(
    const law::AssistInput<Numerics>& raw) noexcept {
  const auto in = law_detail::sanitize(raw);
  const bool on = pedalling(params_, in);
  sector_time_s_ += in.dt_s;
  sector_force_sum_n_ += params_.fan_rider_thrust_per_nm * std::max(0.0, in.pedal_torque_nm);
  if (sector_ticks_ < fan_detail::kMaxWindowTicks) ++sector_ticks_;
  const std::uint32_t sector = law_detail::angle_counts(in.crank_angle) >> fan_detail::kSectorShift;
  if (!has_sector_) {
    has_sector_ = true;
    sector_ = sector;
    restart();
  } else if (sector != sector_) {
    const auto forward = static_cast<int>((sector - sector_) & (fan_detail::kAngleSectors - 1));
    if (forward >= 1 && forward <= 4 && on) {
      sector_sample(in.wheel_speed_mps, sector_time_s_);
      sector_time_s_ = 0.0;
      sector_force_sum_n_ = 0.0;
      sector_ticks_ = 0;
    } else {
      restart();  // backwards, a jump, or not pedalling: the periodic history is void
    }
    sector_ = sector;
  }
  if (sector_time_s_ > params_.standstill_timeout_s) restart();
  return out_.finish(on ? force_n_ * torque_per_n_ : 0.0, in.dt_s);
}

void FanRepetitiveAngle::reset(const law::AssistSeed<Numerics>& seed) noexcept {
  restart();
  has_sector_ = false;
  out_.start_handover(seed);
}

}  // namespace ebike::flt
