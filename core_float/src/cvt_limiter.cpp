#include "ebike/cvt/limiter.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::cvt {

namespace {

double clampd(double x, double lo, double hi) noexcept { return std::min(std::max(x, lo), hi); }

// False for NaN and inf as well as for |x| > bound (written to fail closed).
bool within(double x, double bound) noexcept { return std::fabs(x) <= bound; }

bool positive_finite(double x) noexcept { return std::isfinite(x) && x > 0.0; }

bool config_ok(const CvtLimiterParams& p) noexcept {
  const DrivetrainParams& d = p.drivetrain;
  return positive_finite(p.dt_s) && p.dt_s <= 0.05 && positive_finite(p.assist_cutoff_speed_mps) &&
         positive_finite(p.cutoff_fade_mps) && p.cutoff_fade_mps < p.assist_cutoff_speed_mps &&
         positive_finite(p.mg2_max_torque_nm) && positive_finite(p.mg2_max_power_w) &&
         positive_finite(p.mg2_max_rate_nm_s) && positive_finite(p.mg1_max_speed_rad_s) &&
         positive_finite(p.mg1_max_accel_rad_s2) && positive_finite(p.safe_stop_time_s) &&
         positive_finite(p.mg1_max_torque_nm) && p.mg1_max_torque_nm <= kMg1TorqueNoCapNm &&
         positive_finite(p.safe_drive_power_w) && std::isfinite(p.mg1_safe_stop_torque_nm) &&
         p.mg1_safe_stop_torque_nm >= 0.0 && std::isfinite(p.fault_range_factor) &&
         p.fault_range_factor >= 1.0 && positive_finite(p.max_bike_speed_mps) &&
         positive_finite(p.max_wheel_speed_rad_s) && positive_finite(d.rho) &&
         positive_finite(d.k_mg1_sun) && positive_finite(d.wheel_radius_m) &&
         // A necessary condition on the stop torque (crank_stop_time_s): evaluated at the torque
         // that is applied, clipped to the cap, against the window of whole ticks that runs
         // (one place for the rule; assistd's config reports it at the key's file:line:column).
         crank_stop_time_s(d, std::min(p.mg1_safe_stop_torque_nm, p.mg1_max_torque_nm),
                           kSafeStopCadenceRadS) <= stop_window_s(p.safe_stop_time_s, p.dt_s);
}

// Moves `state` toward `target` by at most `step`.
double slew(double state, double target, double step) noexcept {
  return state + clampd(target - state, -step, step);
}

}  // namespace

CvtLimiter::CvtLimiter(const CvtLimiterParams& params) noexcept : p_(params) {
  if (!config_ok(p_)) {
    // Permanent: outputs stay exactly zero (every bound below is 0).
    latched_bits_ = kCvtLimBadConfig;
    status_.fault_bits = latched_bits_;
    status_.safe_mode = true;
    out_.mg1_torque_limit_nm = 0.0;
    return;
  }
  // Willis (seed 002 sec. 2.1.2) with w_crank = 0: w_mg1 = (1 + rho) / (rho K_ms) w_wheel.
  willis_wheel_ = freewheel_mg1_per_wheel(p_.drivetrain);
  mg2_step_nm_ = p_.mg2_max_rate_nm_s * p_.dt_s;
  mg1_step_rad_s_ = p_.mg1_max_accel_rad_s2 * p_.dt_s;
  // Safe ramp: the largest gap is 2 x max (from one bound to the other); covering it in
  // safe_stop_time_s needs 2 max / T. The target itself moves with the wheel: braking at 1 g is
  // 9.81 / r_w = 28 rad/s^2 at the wheel, 410 rad/s^2 at MG1 (10 % of 2 max / T for the
  // defaults), so the ramp gets 25 % on top. Never slower than the normal slew.
  safe_step_rad_s_ =
      std::max(1.25 * 2.0 * p_.mg1_max_speed_rad_s / p_.safe_stop_time_s, p_.mg1_max_accel_rad_s2) *
      p_.dt_s;
  inv_fade_ = 1.0 / p_.cutoff_fade_mps;
  safe_cap_wheel_w_ = p_.safe_drive_power_w / willis_wheel_;
  // The cap rises from 0 to the full torque in safe_stop_time_s: leaving safe mode, MG1 takes
  // the rider's torque back over the same time the crank stop takes, not in one tick.
  cap_step_nm_ = p_.mg1_max_torque_nm * p_.dt_s / p_.safe_stop_time_s;
  // The stop window in whole ticks, the count the converter gives the fixed twin; fmin keeps an
  // absurd T / dt inside 32 bits. The brake's impulse after a normal ride is T_stop W: the
  // impulse that stops a crank at the design's highest cadence (config_ok, crank_stop_time_s).
  stop_torque_nm_ = std::min(p_.mg1_safe_stop_torque_nm, p_.mg1_max_torque_nm);
  impulse_max_ =
      stop_torque_nm_ * static_cast<double>(stop_window_ticks(p_.safe_stop_time_s, p_.dt_s));
  // As after a normal ride: the first entry into safe mode brakes with T_stop for W ticks.
  base_cap_nm_ = p_.mg1_max_torque_nm;
  run_impulse_ = impulse_max_;
  run_peak_nm_ = p_.mg1_max_torque_nm;
  out_.mg1_torque_limit_nm = p_.mg1_max_torque_nm;
}

double CvtLimiter::mg1_cap(double limit_nm, bool safe_mode, CvtLimiterStatus& st) noexcept {
  // The base cap: falls at once, rises at most T_max per safe_stop_time_s. It, not the brake,
  // is the slew's state, so that a brake never lifts the cap of the ticks after it.
  base_cap_nm_ = std::min(limit_nm, base_cap_nm_ + cap_step_nm_);
  double cap = base_cap_nm_;
  double beta = 0.0;
  if (safe_mode) {
    if (!was_safe_ && run_peak_nm_ > 0.0) {
      // Entry: the brake takes out what the cap let MG1 put into the crank during the run
      // just ended (impulse matching), at no more than the run's peak (no kick) nor T_stop. A
      // brake still pending merges: its next tick's torque min(L, R) (continuous in R: a brake
      // on its last, partial tick does not lift the level) and the SUM of the impulses,
      // saturated at T_stop W: an exit in the middle of a brake adds its I to what the crank
      // still holds, and a max() would under-brake it (docs/cvt-control.md "The stop brake").
      // The impulse needs no min(I, L W): out of safe mode b rises by T_max / W per tick, so a
      // run whose peak A is below T_stop lasted < A W / T_max ticks and I < A W; above it
      // I <= T_stop W by its saturation.
      const double level = std::min(stop_torque_nm_, run_peak_nm_);
      brake_level_nm_ = std::max(level, std::min(brake_level_nm_, brake_impulse_));
      brake_impulse_ = std::min(impulse_max_, brake_impulse_ + run_impulse_);
    }
    if (!was_safe_) {
      run_impulse_ = 0.0;
      run_peak_nm_ = 0.0;
    }
    beta = std::min(brake_level_nm_, brake_impulse_);
    brake_impulse_ -= beta;
    // Below one Q8_23 LSB x tick (the fixed twin's resolution): spent. Keeps a rounding residue
    // of the subtractions from adding a tick of "stop" after the window.
    if (brake_impulse_ < 0x1p-23) brake_impulse_ = 0.0;
    // b <= its limit <= T_max and beta <= L <= min(T_stop, T_max): no clamp needed.
    cap = std::max(cap, beta);
  } else {
    run_impulse_ = std::min(impulse_max_, run_impulse_ + cap);
    run_peak_nm_ = std::max(run_peak_nm_, cap);
  }
  was_safe_ = safe_mode;
  st.mg1_base_cap_nm = base_cap_nm_;
  st.mg1_brake_nm = beta;
  st.stop_window = beta > 0.0;
  return cap;
}

void CvtLimiter::reset() noexcept {
  // The outputs continue: after a latch safe mode has already zeroed MG2; without one, a routine
  // reset while riding must not cut the support in one tick.
  latched_bits_ &= kCvtLimBadConfig;
  status_ = CvtLimiterStatus{};
  status_.fault_bits = latched_bits_;
  status_.safe_mode = latched_bits_ != 0;
}

Command CvtLimiter::step(const CvtLimiterInput& in) noexcept {
  if (latched_bits_ & kCvtLimBadConfig) {
    out_ = Command{};
    out_.mg1_torque_limit_nm = 0.0;  // MG1 free: no drive at all
    status_ = CvtLimiterStatus{};
    status_.fault_bits = latched_bits_;
    status_.safe_mode = true;
    return out_;
  }
  std::uint32_t bits = 0;
  CvtLimiterStatus st{};
  const Command& c = in.command;
  const Estimate& e = in.estimate;

  // 1. Command plausibility: a NaN, inf or a word far beyond its bound latches. bad_command is
  //    this tick's verdict apart from the latch: a caller that swapped in a new strategy while
  //    latched still learns that the new one's command is bad.
  const bool bad_mg1 =
      !within(c.mg1_speed_target_rad_s, p_.fault_range_factor * p_.mg1_max_speed_rad_s);
  const bool bad_mg2 =
      !within(c.mg2_torque_target_nm, p_.fault_range_factor * p_.mg2_max_torque_nm);
  if (bad_mg1) latched_bits_ |= kCvtLimBadMg1Command;
  if (bad_mg2) latched_bits_ |= kCvtLimBadMg2Command;
  st.bad_command = bad_mg1 || bad_mg2;

  // 2. Estimate plausibility. Without a trustworthy speed neither the cut-off nor the power
  //    bound can be checked, so MG2 is off; not latched (the estimator is converging or has its
  //    own fault handling).
  st.estimate_ok = e.valid && within(e.bike_speed_mps, p_.max_bike_speed_mps) &&
                   within(e.wheel_speed_rad_s, p_.max_wheel_speed_rad_s);
  if (!st.estimate_ok) bits |= kCvtLimEstimateInvalid;
  // |w| <= max_wheel_speed_rad_s when estimate_ok (<= 200 rad/s, assistd.toml's range): |w_fw| <=
  // 2920 rad/s.
  const double w_fw = st.estimate_ok ? willis_wheel_ * e.wheel_speed_rad_s : 0.0;
  st.freewheel_mg1_rad_s = clampd(w_fw, -p_.mg1_max_speed_rad_s, p_.mg1_max_speed_rad_s);

  // 3. Safe mode: MG2 off at once; MG1 to the electronic freewheel (crank still, bike rolling),
  //    or held where it is without an estimate of the wheel speed.
  if (in.force_safe) bits |= kCvtLimForcedSafe;
  st.safe_mode = in.force_safe || latched();
  // The MG1 torque cap. With massless gears the gear set puts (1 + rho) / (rho K_ms) T_mg1 on the
  // wheel (drivetrain.hpp), i.e. the drive power T_mg1 |w_fw|, whether the crank stands or the
  // rider spins it (his share is MG1's reaction too). So T <= P_safe / |w_fw| bounds it; the
  // stop brake (mg1_cap) lets MG1 brake a turning crank to rest (docs/cvt-control.md). Without
  // a wheel speed the power cannot be bounded: 0, MG1 free.
  double limit = p_.mg1_max_torque_nm;
  if (st.safe_mode) {
    limit = 0.0;
    if (st.estimate_ok) {
      // P_safe / |w_fw| written as (P_safe / 14.6) / |w_wheel|, as the fixed twin computes it.
      const double w = std::fabs(e.wheel_speed_rad_s);
      limit = p_.mg1_max_torque_nm * w > safe_cap_wheel_w_ ? safe_cap_wheel_w_ / w
                                                           : p_.mg1_max_torque_nm;
    }
  }
  const double cap = mg1_cap(limit, st.safe_mode, st);
  if (cap < p_.mg1_max_torque_nm) bits |= kCvtLimMg1TorqueCap;
  st.mg1_torque_cap_nm = cap;

  if (st.safe_mode) {
    const double target = st.estimate_ok ? st.freewheel_mg1_rad_s : out_.mg1_speed_target_rad_s;
    const double mg1 = slew(out_.mg1_speed_target_rad_s, target, safe_step_rad_s_);
    if (mg1 != target) bits |= kCvtLimMg1Slew;
    out_ = Command{mg1, 0.0, cap};
    st.rate_limited = (bits & kCvtLimMg1Slew) != 0;
    st.fault_bits = bits | latched_bits_;
    status_ = st;
    return out_;
  }

  // 4. MG2 gate: level 0 and the brake cut at once (and the slew restarts from zero).
  double mg2 = 0.0;
  if (in.assist_level == 0) bits |= kCvtLimAssistOff;
  if (in.brake) bits |= kCvtLimBrake;
  const bool gated = in.assist_level == 0 || in.brake || !st.estimate_ok;
  if (!gated) {
    // 5. Slew toward the request within the torque bound (both signs: regeneration too).
    const double request =
        clampd(c.mg2_torque_target_nm, -p_.mg2_max_torque_nm, p_.mg2_max_torque_nm);
    mg2 = slew(out_.mg2_torque_target_nm, request, mg2_step_nm_);
    if (mg2 != request) bits |= kCvtLimMg2Slew;

    // 6. Envelope. Speed: the larger of the estimator's bike speed and the wheel speed times
    //    the radius (either alone may lag; the cut-off must not). Linear fade to 0 at the
    //    cut-off, for both signs of torque (regeneration above 25 km/h is not the rider's
    //    backward pedalling the law regenerates for, and the limiter cannot tell).
    const double v = std::max(std::fabs(e.bike_speed_mps),
                              std::fabs(e.wheel_speed_rad_s) * p_.drivetrain.wheel_radius_m);
    const double fade = clampd((p_.assist_cutoff_speed_mps - v) * inv_fade_, 0.0, 1.0);
    double bound = p_.mg2_max_torque_nm * fade;
    if (fade < 1.0) {
      bits |= fade > 0.0 ? kCvtLimSpeedFade : kCvtLimOverSpeed;
      st.speed_cut = true;
    }
    // Drive power |T w| <= P when T drives the wheel the way it turns (T w > 0); a torque
    // against the motion regenerates and is bounded by the torque limit alone.
    const double w = e.wheel_speed_rad_s;
    const bool driving = (mg2 > 0.0 && w > 0.0) || (mg2 < 0.0 && w < 0.0);
    if (driving && std::fabs(mg2 * w) > p_.mg2_max_power_w) {
      const double power_bound = p_.mg2_max_power_w / std::fabs(w);
      if (power_bound < bound) {
        bound = power_bound;
        bits |= kCvtLimPowerLimited;
        st.power_limited = true;
      }
    }
    mg2 = clampd(mg2, -bound, bound);
    st.mg2_bound_nm = bound;
  }

  // 7. MG1: clamp, then slew (bounds the speed controller's step even if the law jumps).
  double mg1_req = c.mg1_speed_target_rad_s;
  if (std::fabs(mg1_req) > p_.mg1_max_speed_rad_s) {
    mg1_req = clampd(mg1_req, -p_.mg1_max_speed_rad_s, p_.mg1_max_speed_rad_s);
    bits |= kCvtLimMg1Clamped;
  }
  const double mg1 = slew(out_.mg1_speed_target_rad_s, mg1_req, mg1_step_rad_s_);
  if (mg1 != mg1_req) bits |= kCvtLimMg1Slew;

  out_ = Command{mg1, mg2, cap};
  st.rate_limited = (bits & (kCvtLimMg1Slew | kCvtLimMg2Slew)) != 0;
  st.fault_bits = bits | latched_bits_;
  status_ = st;
  return out_;
}

}  // namespace ebike::cvt
