// Fixed-point twin of core_float/src/cvt_limiter.cpp: the same rules, numbered the same.
// No floating point here (cross-built with -mgeneral-regs-only).
#include "ebike/fixed/cvt/limiter.hpp"

#include <cstdint>

#include "ebike/fixed/divide.hpp"

namespace ebike::fixed::cvt {

namespace {

template <int I, int F>
bool within(Q<I, F> x, Q<I, F> bound) noexcept {
  return abs(x) <= bound;
}

template <int I, int F>
Q<I, F> slew(Q<I, F> state, Q<I, F> target, Q<I, F> step) noexcept {
  return state + clamp(target - state, -step, step);
}

// P / |w| for both power bounds (MG2's and the safe MG1 cap): one copy of the rounding division
// on the Cortex-M0+, whose size budget is tight.
[[gnu::noinline]] Torque power_quotient(Q16_15 power, ShaftSpeed w_abs) noexcept {
  return div<Torque>(power, w_abs);
}

// The stop brake's torque of a tick, min(L, R): R < L is a word (R is in Q8_23 LSB x ticks).
Torque brake_torque(Torque level, std::int64_t impulse) noexcept {
  return impulse < std::int64_t{level.raw()} ? Torque::from_raw(impulse) : level;
}

bool config_ok(const CvtLimiterParams& p) noexcept {
  // The host converter checks the float values; here only what a hand-built struct could break
  // (non-positive bounds and steps, saturated plausibility limits; a zero stop torque or window
  // would disable the stop brake silently, which the float core's crank-stop check refuses).
  return p.config_ok && p.assist_cutoff_speed_mps > BikeSpeed{} && p.inv_fade > Q5_26{} &&
         p.mg2_max_torque_nm > Torque{} && p.mg2_max_power_w > Q16_15{} &&
         p.mg2_step_nm > Torque{} && p.mg1_max_speed_rad_s > MotorSpeed{} &&
         p.mg1_step_rad_s > MotorSpeed{} && p.safe_step_rad_s > MotorSpeed{} &&
         p.wheel_radius_m > Q0_31{} && p.mg1_fault_rad_s >= p.mg1_max_speed_rad_s &&
         p.mg1_fault_rad_s < MotorSpeed::max() && p.mg2_fault_nm >= p.mg2_max_torque_nm &&
         p.mg2_fault_nm < Torque::max() && p.max_bike_speed_mps > BikeSpeed{} &&
         p.max_bike_speed_mps < BikeSpeed::max() && p.max_wheel_speed_rad_s > ShaftSpeed{} &&
         p.max_wheel_speed_rad_s < ShaftSpeed::max() && p.mg1_max_torque_nm > Torque{} &&
         p.mg1_safe_stop_torque_nm > Torque{} && p.safe_cap_wheel_w > Q16_15{} &&
         p.mg1_cap_step_nm > Torque{} && p.stop_ticks > 0u;
}

}  // namespace

CvtLimiter::CvtLimiter(const CvtLimiterParams& params) noexcept : p_(params) {
  if (!config_ok(p_)) {
    latched_bits_ = kCvtLimBadConfig;
    status_.fault_bits = latched_bits_;
    status_.safe_mode = true;
    out_.mg1_torque_limit_nm = Torque{};
    return;
  }
  stop_torque_ = min(p_.mg1_safe_stop_torque_nm, p_.mg1_max_torque_nm);
  impulse_max_ = std::int64_t{stop_torque_.raw()} * std::int64_t{p_.stop_ticks};
  base_cap_ = p_.mg1_max_torque_nm;
  run_peak_ = p_.mg1_max_torque_nm;
  run_impulse_ = impulse_max_;
  out_.mg1_torque_limit_nm = p_.mg1_max_torque_nm;
}

Torque CvtLimiter::mg1_cap(Torque limit, bool safe_mode, CvtLimiterStatus& st) noexcept {
  // As the float twin: the base cap is the slew's state; the brake only lifts this tick.
  base_cap_ = min(limit, base_cap_ + p_.mg1_cap_step_nm);
  Torque cap = base_cap_;
  Torque beta{};
  if (safe_mode) {
    if (!was_safe_) {
      if (run_peak_ > Torque{}) {
        // Entry: level min(T_stop, peak), impulse the run's sum, merged with a pending brake's
        // next-tick torque min(L, R) and, by a sum saturated at T_stop W, its impulse (float
        // twin). Both terms <= T_stop W < 2^33: the sum cannot overflow.
        brake_level_ =
            max(min(stop_torque_, run_peak_), brake_torque(brake_level_, brake_impulse_));
        brake_impulse_ += run_impulse_;
        if (brake_impulse_ > impulse_max_) brake_impulse_ = impulse_max_;
      }
      run_impulse_ = 0;
      run_peak_ = Torque{};
    }
    beta = brake_torque(brake_level_, brake_impulse_);
    brake_impulse_ -= beta.raw();
    // b <= its limit <= T_max and beta <= L <= min(T_stop, T_max): no clamp needed.
    cap = max(cap, beta);
  } else {
    run_impulse_ += cap.raw();
    if (run_impulse_ > impulse_max_) run_impulse_ = impulse_max_;
    run_peak_ = max(run_peak_, cap);
  }
  was_safe_ = safe_mode;
  st.mg1_base_cap_nm = base_cap_;
  st.mg1_brake_nm = beta;
  st.stop_window = beta > Torque{};
  return cap;
}

void CvtLimiter::reset() noexcept {
  // As the float twin: the outputs continue (MG2 is already 0 after a latch).
  latched_bits_ &= kCvtLimBadConfig;
  status_ = CvtLimiterStatus{};
  status_.fault_bits = latched_bits_;
  status_.safe_mode = latched_bits_ != 0;
}

Command CvtLimiter::step(const CvtLimiterInput& in) noexcept {
  if (latched_bits_ & kCvtLimBadConfig) {
    out_ = Command{};
    out_.mg1_torque_limit_nm = Torque{};  // MG1 free
    status_ = CvtLimiterStatus{};
    status_.fault_bits = latched_bits_;
    status_.safe_mode = true;
    return out_;
  }
  std::uint32_t bits = 0;
  CvtLimiterStatus st{};
  const Command& c = in.command;
  const Estimate& e = in.estimate;

  // 1. Command plausibility (a NaN arrives as a saturated word, beyond the fault range).
  const bool bad_mg1 = !within(c.mg1_speed_target_rad_s, p_.mg1_fault_rad_s);
  const bool bad_mg2 = !within(c.mg2_torque_target_nm, p_.mg2_fault_nm);
  if (bad_mg1) latched_bits_ |= kCvtLimBadMg1Command;
  if (bad_mg2) latched_bits_ |= kCvtLimBadMg2Command;
  st.bad_command = bad_mg1 || bad_mg2;

  // 2. Estimate plausibility.
  st.estimate_ok = e.valid && within(e.bike_speed_mps, p_.max_bike_speed_mps) &&
                   within(e.wheel_speed_rad_s, p_.max_wheel_speed_rad_s);
  if (!st.estimate_ok) bits |= kCvtLimEstimateInvalid;
  // |w| <= max_wheel_speed_rad_s (<= 200 rad/s, assistd.toml's range) times 14.6 = 2920 rad/s:
  // inside Q12_19 (4096) before the clamp.
  const MotorSpeed w_fw =
      st.estimate_ok ? mul<MotorSpeed>(p_.willis_wheel, e.wheel_speed_rad_s) : MotorSpeed{};
  st.freewheel_mg1_rad_s = clamp(w_fw, -p_.mg1_max_speed_rad_s, p_.mg1_max_speed_rad_s);

  // 3. Safe mode, and the MG1 torque cap (as the float twin).
  if (in.force_safe) bits |= kCvtLimForcedSafe;
  st.safe_mode = in.force_safe || latched();
  Torque limit = p_.mg1_max_torque_nm;
  if (st.safe_mode) {
    limit = Torque{};
    if (st.estimate_ok) {
      // P_safe / |w_fw| as (P_safe / 14.6) / |w_wheel|: the MG2 bound's product and quotient
      // formats (code shared). 12 N·m x 200 rad/s = 2400: inside Q16_15.
      const ShaftSpeed w = abs(e.wheel_speed_rad_s);
      limit = mul<Q16_15>(p_.mg1_max_torque_nm, w) > p_.safe_cap_wheel_w
                  ? power_quotient(p_.safe_cap_wheel_w, w)
                  : p_.mg1_max_torque_nm;
    }
  }
  const Torque cap = mg1_cap(limit, st.safe_mode, st);
  if (cap < p_.mg1_max_torque_nm) bits |= kCvtLimMg1TorqueCap;
  st.mg1_torque_cap_nm = cap;

  if (st.safe_mode) {
    const MotorSpeed target = st.estimate_ok ? st.freewheel_mg1_rad_s : out_.mg1_speed_target_rad_s;
    const MotorSpeed mg1 = slew(out_.mg1_speed_target_rad_s, target, p_.safe_step_rad_s);
    if (mg1 != target) bits |= kCvtLimMg1Slew;
    out_ = Command{mg1, Torque{}, cap};
    st.rate_limited = (bits & kCvtLimMg1Slew) != 0;
    st.fault_bits = bits | latched_bits_;
    status_ = st;
    return out_;
  }

  // 4. MG2 gate.
  Torque mg2{};
  if (in.assist_level == 0) bits |= kCvtLimAssistOff;
  if (in.brake) bits |= kCvtLimBrake;
  const bool gated = in.assist_level == 0 || in.brake || !st.estimate_ok;
  if (!gated) {
    // 5. Slew toward the clamped request.
    const Torque request =
        clamp(c.mg2_torque_target_nm, -p_.mg2_max_torque_nm, p_.mg2_max_torque_nm);
    mg2 = slew(out_.mg2_torque_target_nm, request, p_.mg2_step_nm);
    if (mg2 != request) bits |= kCvtLimMg2Slew;

    // 6. Envelope: speed fade, then drive power.
    const BikeSpeed v_wheel = mul<BikeSpeed>(abs(e.wheel_speed_rad_s), p_.wheel_radius_m);
    const BikeSpeed v = max(abs(e.bike_speed_mps), v_wheel);
    // (cut-off - v) / fade reaches 12.5 at standstill: Q1_30 saturates at 2, then the clamp.
    const Fraction fade = clamp(mul<Fraction>(p_.assist_cutoff_speed_mps - v, p_.inv_fade),
                                Fraction{}, Fraction::one());
    Torque bound = mul<Torque>(p_.mg2_max_torque_nm, fade);
    if (fade < Fraction::one()) {
      bits |= fade > Fraction{} ? kCvtLimSpeedFade : kCvtLimOverSpeed;
      st.speed_cut = true;
    }
    const ShaftSpeed w = e.wheel_speed_rad_s;
    const bool driving =
        (mg2 > Torque{} && w > ShaftSpeed{}) || (mg2 < Torque{} && w < ShaftSpeed{});
    // |T w| <= 100 N·m x 200 rad/s = 20000 W (assistd.toml's ranges): inside Q16_15 (65536).
    if (driving && mul<Q16_15>(abs(mg2), abs(w)) > p_.mg2_max_power_w) {
      const Torque power_bound = power_quotient(p_.mg2_max_power_w, abs(w));
      if (power_bound < bound) {
        bound = power_bound;
        bits |= kCvtLimPowerLimited;
        st.power_limited = true;
      }
    }
    mg2 = clamp(mg2, -bound, bound);
    st.mg2_bound_nm = bound;
  }

  // 7. MG1: clamp, then slew.
  MotorSpeed mg1_req = c.mg1_speed_target_rad_s;
  if (abs(mg1_req) > p_.mg1_max_speed_rad_s) {
    mg1_req = clamp(mg1_req, -p_.mg1_max_speed_rad_s, p_.mg1_max_speed_rad_s);
    bits |= kCvtLimMg1Clamped;
  }
  const MotorSpeed mg1 = slew(out_.mg1_speed_target_rad_s, mg1_req, p_.mg1_step_rad_s);
  if (mg1 != mg1_req) bits |= kCvtLimMg1Slew;

  out_ = Command{mg1, mg2, cap};
  st.rate_limited = (bits & (kCvtLimMg1Slew | kCvtLimMg2Slew)) != 0;
  st.fault_bits = bits | latched_bits_;
  status_ = st;
  return out_;
}

}  // namespace ebike::fixed::cvt
