// Fixed-point twin of core_float/src/cvt_control.cpp: the same steps, numbered the same.
// No floating point here (cross-built with -mgeneral-regs-only).
#include "ebike/fixed/cvt/control.hpp"

#include <cstdint>

namespace ebike::fixed::cvt {

namespace {

template <int I, int F>
bool within(Q<I, F> x, Q<I, F> bound) noexcept {
  return abs(x) <= bound;
}

// Seed 002 sec. 3.3.3, as rate_limit() in the float law.
CrankState rate_limit(CrankState state, CrankState request, CrankState rise,
                      CrankState fall) noexcept {
  const CrankState zero{};
  if ((state > zero && request < zero) || (state < zero && request > zero)) request = zero;
  const CrankState step = abs(request) > abs(state) ? rise : fall;
  return state + clamp(request - state, -step, step);
}

}  // namespace

void CadenceController::reset() noexcept {
  crank_target_ = CrankState{};
  mg1_target_ = MotorSpeed{};
  torque_filtered_ = Torque{};
  peak_current_ = Torque{};
  peak_previous_ = Torque{};
  stop_filtered_ = Torque{};
  upper_half_ = false;
  guard_active_ = false;
  status_ = ControlStatus{};
}

void CadenceController::reset(const Estimate& estimate) noexcept {
  reset();
  if (!plausible(estimate)) return;
  crank_target_ = q_cast<CrankState>(estimate.crank_speed_rad_s);
  mg1_target_ = clamp(estimate.mg1_speed_rad_s, -p_.mg1_target_max_rad_s, p_.mg1_target_max_rad_s);
  torque_filtered_ = estimate.cyclist_torque_nm;
  const Q9_22 wide =
      q_cast<Q9_22>(estimate.cyclist_offset_nm) + q_cast<Q9_22>(estimate.cyclist_max_nm);
  const Torque envelope = q_cast<Torque>(
      clamp(wide, -q_cast<Q9_22>(p_.max_torque_nm), q_cast<Q9_22>(p_.max_torque_nm)));
  peak_current_ = envelope;
  peak_previous_ = envelope;
  stop_filtered_ = min(envelope, p_.torque_threshold_nm);
  upper_half_ = (estimate.crank_angle.raw() >> 31) != 0;
}

bool CadenceController::plausible(const Estimate& e) const noexcept {
  return e.valid && within(e.bike_speed_mps, p_.max_bike_speed_mps) &&
         within(e.wheel_speed_rad_s, p_.max_wheel_speed_rad_s) &&
         within(e.crank_speed_rad_s, p_.max_crank_speed_rad_s) &&
         within(e.mg1_speed_rad_s, p_.max_mg1_speed_rad_s) &&
         within(e.cyclist_torque_nm, p_.max_torque_nm) &&
         within(e.cyclist_offset_nm, p_.max_torque_nm) &&
         within(e.cyclist_max_nm, p_.max_torque_nm);
}

Q5_26 CadenceController::support_factor(BikeSpeed v) const noexcept {
  constexpr auto kLast = static_cast<std::int64_t>(kSupportNodes - 1);
  const Q6_25 x = clamp(mul<Q6_25>(v, p_.inv_support_step), Q6_25{}, Q6_25::from_int(kLast));
  // Integer part and fraction of x (x >= 0): the top bits index the table.
  std::int64_t i = x.raw() >> Q6_25::frac_bits;
  Q6_25 f = Q6_25::from_raw(x.raw() & ((std::int32_t{1} << Q6_25::frac_bits) - 1));
  if (i >= kLast) {
    i = kLast - 1;
    f = Q6_25::one();
  }
  const auto k = static_cast<std::size_t>(i);
  const Q5_26 lo = p_.support_table[k];
  const Q5_26 hi = p_.support_table[k + 1];
  return lo + mul<Q5_26>(hi - lo, f);
}

Command CadenceController::step(const Estimate& e) noexcept {
  ControlStatus s{};
  if (!plausible(e)) {
    s.input_fault = true;
    s.crank_target_rad_s = crank_target_;
    status_ = s;
    return Command{mg1_target_, Torque{}};
  }
  const BikeSpeed v = e.bike_speed_mps;
  const Torque torque = e.cyclist_torque_nm;
  // Sum in Q9_22 (offset + max can exceed 256 N·m before the clamp, as in the float law).
  const Q9_22 envelope_wide = q_cast<Q9_22>(e.cyclist_offset_nm) + q_cast<Q9_22>(e.cyclist_max_nm);
  const Torque envelope = q_cast<Torque>(
      clamp(envelope_wide, -q_cast<Q9_22>(p_.max_torque_nm), q_cast<Q9_22>(p_.max_torque_nm)));

  // 1a. Stroke envelope (seed 002 sec. 3.3.2), as the float law; the half-turn is the top bit of
  // the binary crank angle.
  const bool upper = (e.crank_angle.raw() >> 31) != 0;
  if (upper != upper_half_) {
    peak_previous_ = peak_current_;
    peak_current_ = envelope;
    upper_half_ = upper;
  } else {
    peak_current_ = max(peak_current_, envelope);
  }
  stop_filtered_ +=
      mul<Torque>(p_.stop_alpha, min(envelope, p_.torque_threshold_nm) - stop_filtered_);
  if (stop_filtered_ <= p_.stop_torque_nm) {
    peak_current_ = envelope;
    peak_previous_ = envelope;
  }
  s.envelope_nm = max(peak_current_, peak_previous_);

  // 1. Setpoint omega_opt C_v C_T (seed 002 sec. 3.3.2).
  s.c_v = clamp(mul<Fraction>(v, p_.inv_v_switch), -Fraction::one(), Fraction::one());
  s.c_t = Fraction::one();
  if (v > p_.v_fix_mps) {
    s.c_t = clamp(mul<Fraction>(s.envelope_nm - p_.torque_threshold_nm, p_.inv_torque_span),
                  Fraction{}, Fraction::one());
  }
  s.crank_request_rad_s = mul<ShaftSpeed>(p_.omega_opt_rad_s, mul<Fraction>(s.c_v, s.c_t));

  // 2. Rate limiter.
  crank_target_ = rate_limit(crank_target_, q_cast<CrankState>(s.crank_request_rad_s), p_.rise_step,
                             p_.fall_step);

  // 3. Willis.
  MotorSpeed mg1 = mul<MotorSpeed>(p_.willis_wheel, e.wheel_speed_rad_s) -
                   mul<MotorSpeed>(p_.willis_crank, crank_target_);
  bool modified = false;

  // 4. Standstill dead zone.
  s.standstill = e.mode == EstimatorMode::kStandstill || abs(v) < p_.standstill_speed_mps;
  if (s.standstill && abs(mg1) < p_.mg1_dead_zone_rad_s) {
    mg1 = MotorSpeed{};
    s.dead_zone = true;
    modified = true;
  }

  // 5. Step-through guard.
  const Torque induced = mul<Torque>(p_.mg1_per_crank_torque, max(abs(torque), abs(envelope)));
  const MotorSpeed mg1_abs = abs(e.mg1_speed_rad_s);
  // div(P, 0) saturates to Torque::max(), so at standstill the linear branch binds, as in the
  // float law.
  const Torque limit_now =
      max(Torque{}, min(p_.mg1_stall_torque_nm - mul<Torque>(p_.torque_slope, mg1_abs),
                        div<Torque>(p_.mg1_rated_power_w, mg1_abs)));
  if (induced > mul<Torque>(p_.step_through_trip, limit_now)) guard_active_ = true;
  if (guard_active_) {
    const Torque required = mul<Torque>(induced, p_.inv_target_fraction);
    MotorSpeed speed_ok = -MotorSpeed::one();
    if (required < p_.mg1_stall_torque_nm) {
      const Fraction headroom = Fraction::one() - mul<Fraction>(required, p_.inv_stall_torque);
      // div(P, 0) saturates to MotorSpeed::max(): the linear branch binds, as in the float law.
      speed_ok = min(mul<MotorSpeed>(p_.mg1_max_speed_rad_s, headroom),
                     div<MotorSpeed>(p_.mg1_rated_power_w, required));
    }
    if (!(speed_ok > MotorSpeed{})) {
      mg1 = mg1_target_ - p_.fallback_step;
      s.step_through = true;
      s.step_through_fallback = true;
      modified = true;
    } else if (abs(mg1) > speed_ok) {
      mg1 = clamp(mg1, -speed_ok, speed_ok);
      s.step_through = true;
      modified = true;
    } else {
      guard_active_ = false;
    }
  }

  // 6. Saturation at 95 % of the maximum speed.
  if (abs(mg1) > p_.mg1_target_max_rad_s) {
    mg1 = clamp(mg1, -p_.mg1_target_max_rad_s, p_.mg1_target_max_rad_s);
    s.saturated = true;
    modified = true;
  }
  if (modified) {
    // Formed in Q10_21: each term reaches 3.3 x 100 and 0.23 x 1000 rad/s before they cancel,
    // beyond CrankState's +-64.
    const Q10_21 limit = q_cast<Q10_21>(p_.max_crank_speed_rad_s);
    crank_target_ = q_cast<CrankState>(
        clamp(mul<Q10_21>(p_.crank_wheel, e.wheel_speed_rad_s) - mul<Q10_21>(p_.crank_mg1, mg1),
              -limit, limit));
  }
  mg1_target_ = mg1;
  s.crank_target_rad_s = crank_target_;

  // 7. MG2.
  torque_filtered_ += mul<Torque>(p_.filter_alpha, torque - torque_filtered_);
  s.torque_rate_nm_s =
      clamp(mul<TorqueRate>(q_cast<Q9_22>(torque) - q_cast<Q9_22>(torque_filtered_), p_.inv_tau),
            -p_.max_torque_rate, p_.max_torque_rate);
  const Q12_19 rider_at_wheel = mul<Q12_19>(p_.wheel_per_crank_torque, torque);
  Q12_19 mg2{};
  if (s.standstill && torque >= Torque{} && torque < p_.hold_torque_max_nm &&
      envelope < p_.hold_torque_max_nm) {
    mg2 = -rider_at_wheel - mul<Q12_19>(p_.hold_damping_nm_per_mps, v);
    s.crank_hold = true;
  } else if (torque >= Torque{}) {
    s.support_factor = support_factor(v);
    mg2 = mul<Q12_19>(s.support_factor, rider_at_wheel) +
          mul<Q12_19>(p_.diff_support_s, s.torque_rate_nm_s);
  } else {
    s.backpedal = true;
    const Fraction fade = clamp(mul<Fraction>(v, p_.inv_regen_fade), Fraction{}, Fraction::one());
    mg2 = mul<Q12_19>(mul<Q12_19>(p_.regen_factor, rider_at_wheel), fade) +
          mul<Q12_19>(p_.diff_support_s, s.torque_rate_nm_s);
  }
  if (!p_.mg2_fitted) mg2 = Q12_19{};
  const Q12_19 mg2_max = q_cast<Q12_19>(p_.mg2_max_torque_nm);
  mg2 = clamp(mg2, -mg2_max, mg2_max);

  status_ = s;
  return Command{mg1, q_cast<Torque>(mg2)};
}

}  // namespace ebike::fixed::cvt
