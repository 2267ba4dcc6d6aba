#include "ebike/cvt/control.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "ebike/math/angle.hpp"

namespace ebike::cvt {

namespace {

double clampd(double x, double lo, double hi) noexcept { return std::min(std::max(x, lo), hi); }

bool within(double x, double bound) noexcept {
  // False for NaN as well as for |x| > bound.
  return std::fabs(x) <= bound;
}

// Rate limiter of seed 002 sec. 3.3.3: a magnitude that grows is limited to rise (the
// artificial pedal inertia), one that shrinks to fall (the freewheel stop). A request of the
// other sign first brings the target to zero.
double rate_limit(double state, double request, double rise, double fall) noexcept {
  if ((state > 0.0 && request < 0.0) || (state < 0.0 && request > 0.0)) request = 0.0;
  const double step = std::fabs(request) > std::fabs(state) ? rise : fall;
  return state + clampd(request - state, -step, step);
}

}  // namespace

namespace detail {

double velocity_scaling(const CadenceControlParams& p, double v_mps) noexcept {
  return clampd(v_mps / p.v_switch_mps, -1.0, 1.0);
}

double desired_acceleration_mps2(const CadenceControlParams& p, double v_mps) noexcept {
  // Snare's linear decay model, seed 002 sec. 3.3.4: a = c1 - c2 v, never negative.
  return std::max(0.0, p.accel_c1_mps2 - p.accel_c2_per_s * v_mps);
}

double mg1_torque_limit_nm(const CadenceControlParams& p, double mg1_rad_s) noexcept {
  // Seed 002 sec. 3.3.4: a DC motor's torque declines linearly with speed; capped by the rated
  // power like the plant's MG1 (ebike/cvt/plant.hpp).
  const double w = std::fabs(mg1_rad_s);
  const double linear = p.mg1_stall_torque_nm * (1.0 - w / p.mg1_max_speed_rad_s);
  const double power = w > 0.0 ? p.drivetrain.mg1_rated_power_w / w : linear;
  return std::max(0.0, std::min(linear, power));
}

double steady_mg1_speed_rad_s(const CadenceControlParams& p, double v_mps) noexcept {
  const DrivetrainParams& d = p.drivetrain;
  const double wheel = v_mps / d.wheel_radius_m;
  const double crank = p.omega_opt_rad_s * velocity_scaling(p, v_mps);
  // Willis (seed 002 sec. 2.1.2): w_ring + rho w_sun = (1 + rho) w_carrier.
  const double mg1 = ((1.0 + d.rho) * wheel - d.k_ring_crank * crank) / (d.rho * d.k_mg1_sun);
  const double sat = p.mg1_speed_saturation * p.mg1_max_speed_rad_s;
  return clampd(mg1, -sat, sat);
}

double support_factor_formula(const CadenceControlParams& p, double v_mps) noexcept {
  const DrivetrainParams& d = p.drivetrain;
  // Seed 002 sec. 3.3.4 with the Willis-consistent torque ratio (seed-notes): the wheel torque
  // per crank torque is G = (1 + rho) / K_rc (not K_rc (1 - 1/rho)), and the force balance is
  // m a = (1 + f_s) G T_cyc / r_w (the printed "T_total * R_wheel" is dimensionally wrong).
  // T_cyc,max(v) is the rider torque MG1 can still hold at its steady-state speed, at the
  // step-through guard's 90 % (docs/cvt-control.md). m includes the wheels' inertia.
  const double g = (1.0 + d.rho) / d.k_ring_crank;
  const double k_ind = d.k_mg1_sun * d.rho / d.k_ring_crank;
  const double t_cyc_max =
      p.step_through_target * mg1_torque_limit_nm(p, steady_mg1_speed_rad_s(p, v_mps)) / k_ind;
  const double m_eq = carrier_inertia_kgm2(d) / (d.wheel_radius_m * d.wheel_radius_m);
  const double drive = t_cyc_max * g;
  if (!(drive > 0.0)) return p.support_max;
  const double fs = m_eq * desired_acceleration_mps2(p, v_mps) * d.wheel_radius_m / drive - 1.0;
  return clampd(fs, 0.0, p.support_max);
}

std::array<double, kSupportNodes> support_table(const CadenceControlParams& p) noexcept {
  std::array<double, kSupportNodes> t{};
  for (std::size_t i = 0; i < kSupportNodes; ++i) {
    t[i] = support_factor_formula(p, static_cast<double>(i) * p.support_step_mps);
  }
  return t;
}

double stop_filter_alpha(const CadenceControlParams& p) noexcept {
  const double alpha = p.dt_s / p.stop_filter_tau_s;
  return std::isfinite(alpha) && alpha > 0.0 ? std::min(alpha, 1.0) : 1.0;
}

}  // namespace detail

CadenceController::CadenceController(const CadenceControlParams& params) noexcept
    : p_(params), support_table_(detail::support_table(params)) {
  const DrivetrainParams& d = p_.drivetrain;
  // Willis solved for MG1 (seed 002 sec. 3.3.3, with w_ring = K_rc w_crank per seed-notes):
  // w_mg1 = ((1 + rho) w_wheel - K_rc w_crank) / (rho K_ms), and back for the crank.
  willis_wheel_ = freewheel_mg1_per_wheel(d);
  willis_crank_ = d.k_ring_crank / (d.rho * d.k_mg1_sun);
  crank_wheel_ = (1.0 + d.rho) / d.k_ring_crank;
  crank_mg1_ = d.rho * d.k_mg1_sun / d.k_ring_crank;
  wheel_per_crank_torque_ = (1.0 + d.rho) / d.k_ring_crank;
  mg1_per_crank_torque_ = d.k_mg1_sun * d.rho / d.k_ring_crank;
  // Seed 002 sec. 3.3.3: (dw/dt)max = omega_opt C_v(v_fix) / 2 s, (dw/dt)min = omega_opt / 200 ms.
  rise_step_rad_s_ = p_.omega_opt_rad_s * detail::velocity_scaling(p_, p_.v_fix_mps) /
                     p_.build_up_time_s * p_.dt_s;
  fall_step_rad_s_ = p_.omega_opt_rad_s / p_.stop_time_s * p_.dt_s;
  fallback_step_rad_s_ = p_.step_through_fallback_rad_s2 * p_.dt_s;
  mg1_target_max_rad_s_ = p_.mg1_speed_saturation * p_.mg1_max_speed_rad_s;
  torque_slope_ = p_.mg1_stall_torque_nm / p_.mg1_max_speed_rad_s;
  filter_alpha_ = p_.dt_s / p_.torque_rate_tau_s;
  // Inverses, so that the step multiplies like its fixed twin.
  inv_v_switch_ = 1.0 / p_.v_switch_mps;
  inv_torque_span_ = 1.0 / (p_.torque_full_nm - p_.torque_threshold_nm);
  inv_target_fraction_ = 1.0 / p_.step_through_target;
  inv_stall_torque_ = 1.0 / p_.mg1_stall_torque_nm;
  inv_tau_ = 1.0 / p_.torque_rate_tau_s;
  inv_regen_fade_ = 1.0 / p_.regen_fade_speed_mps;
  inv_support_step_ = 1.0 / p_.support_step_mps;
  stop_alpha_ = detail::stop_filter_alpha(p_);
}

void CadenceController::reset() noexcept {
  crank_target_rad_s_ = 0.0;
  mg1_target_rad_s_ = 0.0;
  torque_filtered_nm_ = 0.0;
  peak_current_nm_ = 0.0;
  peak_previous_nm_ = 0.0;
  stop_filtered_nm_ = 0.0;
  upper_half_ = false;
  guard_active_ = false;
  status_ = ControlStatus{};
}

void CadenceController::reset(const Estimate& estimate) noexcept {
  reset();
  if (!plausible(estimate)) return;
  crank_target_rad_s_ = estimate.crank_speed_rad_s;
  mg1_target_rad_s_ =
      clampd(estimate.mg1_speed_rad_s, -mg1_target_max_rad_s_, mg1_target_max_rad_s_);
  torque_filtered_nm_ = estimate.cyclist_torque_nm;
  const double envelope = clampd(estimate.cyclist_offset_nm + estimate.cyclist_max_nm,
                                 -p_.max_torque_nm, p_.max_torque_nm);
  peak_current_nm_ = envelope;
  peak_previous_nm_ = envelope;
  stop_filtered_nm_ = std::min(envelope, p_.torque_threshold_nm);
  upper_half_ = std::isfinite(estimate.crank_angle_rad) &&
                math::wrap_angle_rad(estimate.crank_angle_rad) >= std::numbers::pi;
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

double CadenceController::support_factor(double v_mps) const noexcept {
  const double x = clampd(v_mps * inv_support_step_, 0.0, static_cast<double>(kSupportNodes - 1));
  const auto i = std::min(static_cast<std::size_t>(x), kSupportNodes - 2);
  const double f = x - static_cast<double>(i);
  return support_table_[i] + (support_table_[i + 1] - support_table_[i]) * f;
}

Command CadenceController::step(const Estimate& e) noexcept {
  ControlStatus s{};
  if (!plausible(e)) {
    // Hold: the MG1 target stays (the gear ratio stays), no support. Zeroing MG1 instead
    // would lock the crank to the wheel at K_crank,wheel = 0.301 and spin it up at speed.
    s.input_fault = true;
    s.crank_target_rad_s = crank_target_rad_s_;
    status_ = s;
    return Command{mg1_target_rad_s_, 0.0};
  }
  const double v = e.bike_speed_mps;
  const double torque = e.cyclist_torque_nm;
  // The torque envelope (seed 002 sec. 3.3.2: the DC torque through the sine peaks).
  const double envelope =
      clampd(e.cyclist_offset_nm + e.cyclist_max_nm, -p_.max_torque_nm, p_.max_torque_nm);

  // 1a. Stroke envelope, seed 002 sec. 3.3.2 ("the DC torque that connects all the torque sine
  // peaks"): the largest envelope over the current and the previous crank half-turn, so that a
  // peak is held until the next one; dropped when the rider stops (stop filter, sec. 3.3.2:
  // "the crank should immediately be stopped"). A non-finite angle (it is not checked by
  // plausible(), the law does not otherwise use it) keeps the half-turn.
  const bool upper = std::isfinite(e.crank_angle_rad)
                         ? math::wrap_angle_rad(e.crank_angle_rad) >= std::numbers::pi
                         : upper_half_;
  if (upper != upper_half_) {
    peak_previous_nm_ = peak_current_nm_;
    peak_current_nm_ = envelope;
    upper_half_ = upper;
  } else {
    peak_current_nm_ = std::max(peak_current_nm_, envelope);
  }
  stop_filtered_nm_ +=
      stop_alpha_ * (std::min(envelope, p_.torque_threshold_nm) - stop_filtered_nm_);
  if (stop_filtered_nm_ <= p_.stop_torque_nm) {
    peak_current_nm_ = envelope;
    peak_previous_nm_ = envelope;
  }
  s.envelope_nm = std::max(peak_current_nm_, peak_previous_nm_);

  // 1. Setpoint, seed 002 sec. 3.3.2: omega_crank = omega_opt C_v C_T.
  s.c_v = clampd(v * inv_v_switch_, -1.0, 1.0);
  s.c_t = 1.0;
  if (v > p_.v_fix_mps) {
    s.c_t = clampd((s.envelope_nm - p_.torque_threshold_nm) * inv_torque_span_, 0.0, 1.0);
  }
  s.crank_request_rad_s = p_.omega_opt_rad_s * s.c_v * s.c_t;

  // 2. Rate limiter, seed 002 sec. 3.3.3.
  crank_target_rad_s_ =
      rate_limit(crank_target_rad_s_, s.crank_request_rad_s, rise_step_rad_s_, fall_step_rad_s_);

  // 3. Crank target -> MG1 target through Willis.
  double mg1 = willis_wheel_ * e.wheel_speed_rad_s - willis_crank_ * crank_target_rad_s_;
  bool modified = false;

  // 4. Standstill dead zone, seed 002 sec. 3.3.3: only at standstill (elsewhere it would make
  // the 300 % gear jumps the seed computes).
  s.standstill = e.mode == EstimatorMode::kStandstill || std::fabs(v) < p_.standstill_speed_mps;
  if (s.standstill && std::fabs(mg1) < p_.mg1_dead_zone_rad_s) {
    mg1 = 0.0;
    s.dead_zone = true;
    modified = true;
  }

  // 5. Step-through guard, seed 002 sec. 3.3.4 / figure 18. The rider's torque on MG1 at
  // steady state is K_ms rho / K_rc T_cyc (drivetrain.hpp); the peak of the stroke counts.
  const double induced = mg1_per_crank_torque_ * std::max(std::fabs(torque), std::fabs(envelope));
  const double mg1_abs = std::fabs(e.mg1_speed_rad_s);
  const double limit_now = std::max(
      0.0,
      std::min(p_.mg1_stall_torque_nm - torque_slope_ * mg1_abs,
               mg1_abs > 0.0 ? p_.drivetrain.mg1_rated_power_w / mg1_abs : p_.mg1_stall_torque_nm));
  if (induced > p_.step_through_trip * limit_now) guard_active_ = true;
  if (guard_active_) {
    // |w*| where the induced torque is step_through_target of the limit: T_lim(w*) = T_req on
    // whichever branch (linear or power) binds.
    const double required = induced * inv_target_fraction_;
    double speed_ok = -1.0;
    if (required < p_.mg1_stall_torque_nm) {
      speed_ok = std::min(
          p_.mg1_max_speed_rad_s * (1.0 - required * inv_stall_torque_),
          required > 0.0 ? p_.drivetrain.mg1_rated_power_w / required : p_.mg1_max_speed_rad_s);
    }
    if (!(speed_ok > 0.0)) {
      // Beyond the stall torque no speed holds it: the seed's fallback ramps the target down
      // by 4000 rpm/s, which accelerates the crank.
      mg1 = mg1_target_rad_s_ - fallback_step_rad_s_;
      s.step_through = true;
      s.step_through_fallback = true;
      modified = true;
    } else if (std::fabs(mg1) > speed_ok) {
      mg1 = clampd(mg1, -speed_ok, speed_ok);
      s.step_through = true;
      modified = true;
    } else {
      guard_active_ = false;  // the guard no longer restricts: released (95 % -> 90 % hysteresis)
    }
  }

  // 6. MG1 speed saturation, seed 002 sec. 3.3.4: at most 95 % of the maximum speed.
  if (std::fabs(mg1) > mg1_target_max_rad_s_) {
    mg1 = clampd(mg1, -mg1_target_max_rad_s_, mg1_target_max_rad_s_);
    s.saturated = true;
    modified = true;
  }
  // Anti-windup: the rate limiter continues from the crank speed the command really gives.
  if (modified) {
    crank_target_rad_s_ = clampd(crank_wheel_ * e.wheel_speed_rad_s - crank_mg1_ * mg1,
                                 -p_.max_crank_speed_rad_s, p_.max_crank_speed_rad_s);
  }
  mg1_target_rad_s_ = mg1;
  s.crank_target_rad_s = crank_target_rad_s_;

  // 7. MG2. dT/dt from a first-order filter: (T - T_f) / tau.
  torque_filtered_nm_ += filter_alpha_ * (torque - torque_filtered_nm_);
  s.torque_rate_nm_s = clampd((torque - torque_filtered_nm_) * inv_tau_, -p_.max_torque_rate_nm_s,
                              p_.max_torque_rate_nm_s);
  const double rider_at_wheel = wheel_per_crank_torque_ * torque;
  double mg2 = 0.0;
  if (s.standstill && torque >= 0.0 && torque < p_.hold_torque_max_nm &&
      envelope < p_.hold_torque_max_nm) {
    // Crank hold: cancel the rider's drive on the carrier (Q_carrier of drivetrain.hpp) and
    // damp the residual roll, so a resting foot moves neither the pedals nor the bike. Only
    // for a forward push: a backward push at rest is a rider braking to a stop, not a foot.
    mg2 = -rider_at_wheel - p_.hold_damping_nm_per_mps * v;
    s.crank_hold = true;
  } else if (torque >= 0.0) {
    // Seed 002 sec. 3.3.4: T_MG2 = f_s(v) G T_cyc + f_s^d dT/dt.
    s.support_factor = support_factor(v);
    mg2 = s.support_factor * rider_at_wheel + p_.diff_support_s * s.torque_rate_nm_s;
  } else {
    // Backward pedalling: regeneration proportional to the counter-torque (Deruyter's
    // backward mode), faded in with speed so that it never drives the bike backwards.
    s.backpedal = true;
    const double fade = clampd(v * inv_regen_fade_, 0.0, 1.0);
    mg2 = p_.regen_factor * rider_at_wheel * fade + p_.diff_support_s * s.torque_rate_nm_s;
  }
  if (!p_.drivetrain.mg2_fitted) mg2 = 0.0;
  mg2 = clampd(mg2, -p_.mg2_max_torque_nm, p_.mg2_max_torque_nm);

  status_ = s;
  return Command{mg1, mg2};
}

}  // namespace ebike::cvt
