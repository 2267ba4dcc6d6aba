#include "ebike/cvt/plant.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::cvt {
namespace {

double finite_or_zero(double v) noexcept { return std::isfinite(v) ? v : 0.0; }

double clamp_finite(double v, double lo, double hi) noexcept {
  return std::clamp(finite_or_zero(v), lo, hi);
}

double positive_or(double v, double fallback) noexcept {
  return (std::isfinite(v) && v > 0.0) ? v : fallback;
}

// A state component beyond this is not physical for a bicycle: the plant's last guard.
constexpr double kMaxSpeedRadS = 1.0e4;
constexpr double kMaxAngleRad = 1.0e12;

}  // namespace

double mg1_torque_limit_nm(const Mg1Params& p, double mg1_rad_s) noexcept {
  const double w = std::fabs(finite_or_zero(mg1_rad_s));
  // Seed 002 sec. 3.3.4: "the torque declines linearly with the speed from its maximum value
  // at zero speed"; the rated power caps the middle of that line (docs/cvt-model.md).
  const double linear = p.stall_torque_nm * std::fmax(0.0, 1.0 - w / p.no_load_speed_rad_s);
  constexpr double kRatedPowerW = 750.0;
  const double power_cap = w > 1.0e-9 ? kRatedPowerW / w : linear;
  return std::fmax(0.0, std::fmin(linear, power_cap));
}

double mg2_torque_limit_nm(const DrivetrainParams& d, const Mg2Params& p,
                           double wheel_rad_s) noexcept {
  const double w = std::fabs(finite_or_zero(wheel_rad_s));
  const double power_cap = w > 1.0e-9 ? d.mg2_rated_power_w / w : p.max_torque_nm;
  return std::fmax(0.0, std::fmin(p.max_torque_nm, power_cap));
}

PlantInput sanitised(const PlantParams& p, const PlantInput& in) noexcept {
  PlantInput out;
  out.cyclist_torque_nm = clamp_finite(in.cyclist_torque_nm, -500.0, 500.0);
  out.mg1_speed_target_rad_s =
      clamp_finite(in.mg1_speed_target_rad_s, -p.mg1.max_speed_rad_s, p.mg1.max_speed_rad_s);
  out.mg2_torque_target_nm =
      clamp_finite(in.mg2_torque_target_nm, -p.mg2.max_torque_nm, p.mg2.max_torque_nm);
  // Fail towards no torque: a cap that is not a number leaves MG1 free.
  out.mg1_torque_limit_nm = clamp_finite(in.mg1_torque_limit_nm, 0.0, kMg1TorqueNoCapNm);
  out.gradient_rad = clamp_finite(in.gradient_rad, -0.6, 0.6);
  out.headwind_mps = clamp_finite(in.headwind_mps, -50.0, 50.0);
  out.brake_force_n = clamp_finite(in.brake_force_n, 0.0, p.max_brake_force_n);
  return out;
}

Plant::Plant(const DrivetrainParams& drivetrain, const PlantParams& params) noexcept
    : drivetrain_(drivetrain), params_(params) {
  // Degenerate parameters would divide by zero; fall back to the documented defaults.
  const DrivetrainParams def;
  drivetrain_.rho = positive_or(drivetrain_.rho, def.rho);
  drivetrain_.k_ring_crank = positive_or(drivetrain_.k_ring_crank, def.k_ring_crank);
  drivetrain_.k_mg1_sun = positive_or(drivetrain_.k_mg1_sun, def.k_mg1_sun);
  drivetrain_.j_mg1_kgm2 = positive_or(drivetrain_.j_mg1_kgm2, def.j_mg1_kgm2);
  drivetrain_.j_crank_kgm2 = positive_or(drivetrain_.j_crank_kgm2, def.j_crank_kgm2);
  drivetrain_.j_wheels_kgm2 = positive_or(drivetrain_.j_wheels_kgm2, def.j_wheels_kgm2);
  drivetrain_.wheel_radius_m = positive_or(drivetrain_.wheel_radius_m, def.wheel_radius_m);
  const PlantParams pdef;
  params_.substeps = std::clamp(params_.substeps, 1, 200);
  params_.chain_freeplay_rad = std::isfinite(params_.chain_freeplay_rad)
                                   ? std::clamp(params_.chain_freeplay_rad, 0.0, 1.0)
                                   : pdef.chain_freeplay_rad;
  params_.mg1.no_load_speed_rad_s =
      positive_or(params_.mg1.no_load_speed_rad_s, pdef.mg1.no_load_speed_rad_s);
  params_.mg2.time_constant_s = positive_or(params_.mg2.time_constant_s, 1.0e-6);
  m_sun_ = drivetrain_.j_mg1_kgm2 / (drivetrain_.k_mg1_sun * drivetrain_.k_mg1_sun);
  j_carrier_ = carrier_inertia_kgm2(drivetrain_);
  half_gap_ = 0.5 * params_.chain_freeplay_rad;
  m_ = mass_matrix(drivetrain_);
  const double det = m_.m11 * m_.m22 - m_.m12 * m_.m12;
  inv11_ = m_.m22 / det;
  inv12_ = -m_.m12 / det;
  inv22_ = m_.m11 / det;
  reset(PlantInitial{});
}

void Plant::reset(const PlantInitial& initial) noexcept {
  const DrivetrainParams& p = drivetrain_;
  state_ = PlantState{};
  state_.carrier_rad_s = clamp_finite(initial.speed_mps, -30.0, 30.0) / p.wheel_radius_m;
  state_.crank_rad_s = clamp_finite(initial.crank_rad_s, -50.0, 50.0);
  // Willis (seed 002 sec. 2.1.2): w_ring + rho w_sun = (1 + rho) w_carrier.
  const double ring = p.k_ring_crank * state_.crank_rad_s;
  state_.sun_rad_s = ((1.0 + p.rho) * state_.carrier_rad_s - ring) / p.rho;
  const double gap = clamp_finite(initial.chain_gap_rad, -half_gap_, half_gap_);
  crank0_rad_ = clamp_finite(initial.crank_angle_rad, -kMaxAngleRad, kMaxAngleRad);
  state_.crank_rad = crank0_rad_ + gap;
  if (half_gap_ <= 0.0) {
    state_.chain_side = 1;
  } else if (gap >= half_gap_) {
    state_.chain_side = 1;
  } else if (gap <= -half_gap_) {
    state_.chain_side = -1;
  }
  const double lim = mg1_torque_limit_nm(params_.mg1, mg1_speed(p, state_.sun_rad_s));
  state_.mg1_integrator_nm = clamp_finite(initial.mg1_torque_nm, -lim, lim);
}

double Plant::chain_gap_rad() const noexcept {
  const DrivetrainParams& p = drivetrain_;
  const double ring = (1.0 + p.rho) * state_.carrier_rad - p.rho * state_.sun_rad;
  return state_.crank_rad - crank0_rad_ - ring / p.k_ring_crank;
}

double Plant::kinetic_energy_j() const noexcept {
  const double w_mg1 = mg1_speed_rad_s();
  return 0.5 * (drivetrain_.j_mg1_kgm2 * w_mg1 * w_mg1 +
                drivetrain_.j_crank_kgm2 * state_.crank_rad_s * state_.crank_rad_s +
                j_carrier_ * state_.carrier_rad_s * state_.carrier_rad_s);
}

double Plant::mg1_pi(double target_rad_s, double cap_nm, double h) noexcept {
  const Mg1Params& m = params_.mg1;
  const double w = mg1_speed_rad_s();
  state_.mg1_limit_speed_rad_s = w;
  // The MCU's own limit, lowered by the command's cap (cap >= 0 after sanitised()).
  const double lim = std::fmin(mg1_torque_limit_nm(m, w), cap_nm);
  const double e = target_rad_s - w;
  const double u = m.kp_nm_per_rad_s * e + state_.mg1_integrator_nm;
  const double t = std::clamp(u, -lim, lim);
  // Conditional integration: no wind-up while the output is saturated in the direction the
  // error pushes; the integrator alone never exceeds the limit either.
  const bool saturated_up = u > lim && e > 0.0;
  const bool saturated_down = u < -lim && e < 0.0;
  if (!saturated_up && !saturated_down) {
    state_.mg1_integrator_nm += m.ki_nm_per_rad * e * h;
  }
  state_.mg1_integrator_nm = std::clamp(state_.mg1_integrator_nm, -lim, lim);
  return t;
}

void Plant::step(const PlantInput& input, double dt_s) noexcept {
  if (!std::isfinite(dt_s) || dt_s <= 0.0) {
    return;
  }
  const double dt = std::fmin(dt_s, 0.1);
  const PlantInput in = sanitised(params_, input);
  const DrivetrainParams& p = drivetrain_;
  TickConstants k;
  k.h = dt / static_cast<double>(params_.substeps);
  k.mg2_lag = std::exp(-k.h / params_.mg2.time_constant_s);
  // road_load() at unit speeds gives the per-speed coefficients with the same formulas.
  const RoadLoad at_rest = road_load(p, 0.0, in.gradient_rad, 0.0);
  const RoadLoad unit = road_load(p, 1.0, in.gradient_rad, -1.0);  // v = 1, air speed 0
  k.gravity_nm = at_rest.gravity_nm;
  k.viscous_nm_s = unit.rolling_viscous_nm * p.wheel_radius_m;  // per rad/s of the wheel
  k.aero_coeff = road_load(p, 0.0, 0.0, 1.0).aero_nm;           // per (m/s)^2 of air speed
  // Coulomb friction on the carrier: static rolling (seed 002 sec. 2.1.1 F_fs) + brake.
  k.friction_max_nm = at_rest.rolling_static_nm + in.brake_force_n * p.wheel_radius_m;
  for (int i = 0; i < params_.substeps; ++i) {
    substep(in, k);
  }
  // Last guard: the physics above is bounded for bounded inputs, but a non-finite or absurd
  // state must never leave the plant.
  PlantState& s = state_;
  const bool ok = std::isfinite(s.sun_rad) && std::isfinite(s.carrier_rad) &&
                  std::isfinite(s.crank_rad) && std::fabs(s.sun_rad_s) < kMaxSpeedRadS &&
                  std::fabs(s.carrier_rad_s) < kMaxSpeedRadS &&
                  std::fabs(s.crank_rad_s) < kMaxSpeedRadS && std::isfinite(s.distance_m);
  if (!ok) {
    PlantInitial rest;
    reset(rest);
  }
}

void Plant::substep(const PlantInput& in, const TickConstants& k) noexcept {
  const double h = k.h;
  const DrivetrainParams& p = drivetrain_;
  PlantState& s = state_;
  const double rho = p.rho;
  const double krc = p.k_ring_crank;
  const double kms = p.k_mg1_sun;
  const double jk = p.j_crank_kgm2;

  // --- Drive torques for this substep ---
  const double t_mg1 = mg1_pi(in.mg1_speed_target_rad_s, in.mg1_torque_limit_nm, h);
  if (p.mg2_fitted) {
    // Exact first-order lag of the current loop, then the speed-dependent limit.
    s.mg2_torque_nm =
        in.mg2_torque_target_nm + (s.mg2_torque_nm - in.mg2_torque_target_nm) * k.mg2_lag;
    const double lim = mg2_torque_limit_nm(p, params_.mg2, s.carrier_rad_s);
    s.mg2_torque_nm = std::clamp(s.mg2_torque_nm, -lim, lim);
  } else {
    s.mg2_torque_nm = 0.0;
  }
  s.mg1_torque_nm = t_mg1;
  const double t_cyc = in.cyclist_torque_nm;
  const double t_mg2 = s.mg2_torque_nm;
  // Wilberts' load (drivetrain.hpp road_load) without the static term, which is friction.
  const double air_mps = s.carrier_rad_s * p.wheel_radius_m + in.headwind_mps;
  const double t_smooth =
      k.gravity_nm + k.viscous_nm_s * s.carrier_rad_s + k.aero_coeff * air_mps * std::fabs(air_mps);
  const double friction_max = k.friction_max_nm;

  const double ws0 = s.sun_rad_s;
  const double wc0 = s.carrier_rad_s;
  const double wk0 = s.crank_rad_s;
  const bool rigid_chain = half_gap_ <= 0.0;

  bool engaged = rigid_chain || s.chain_side != 0;
  if (engaged) {
    // Rigid 2-DOF of drivetrain.hpp: M w' = Q.
    const auto q = generalised_forces(p, DriveTorques{t_mg1, t_cyc, t_mg2, t_smooth});
    const double as = inv11_ * q[0] + inv12_ * q[1];
    const double ac = inv12_ * q[0] + inv22_ * q[1];
    // Chain torque at the crank from the crank's own equation J_k a_k = T_cyc - T_chain.
    const double ak = ((1.0 + rho) * ac - rho * as) / krc;
    const double t_chain = t_cyc - jk * ak;
    if (!rigid_chain && static_cast<double>(s.chain_side) * t_chain < 0.0) {
      engaged = false;  // the chain would have to pull: it goes slack this substep
      s.chain_side = 0;
    } else {
      const double ws_pred = ws0 + h * as;
      const double wc_pred = wc0 + h * ac;
      // Friction impulse P on the carrier coordinate: dw = M^-1 (0, P).
      const double p_stick = -wc_pred / inv22_;
      const double p_max = friction_max * h;
      const double impulse = std::clamp(p_stick, -p_max, p_max);
      s.sun_rad_s = ws_pred + inv12_ * impulse;
      s.carrier_rad_s = wc_pred + inv22_ * impulse;
      if (std::fabs(p_stick) <= p_max) {
        s.carrier_rad_s = 0.0;  // stuck: exactly, not to rounding
      }
      s.crank_rad_s = crank_speed(p, s.sun_rad_s, s.carrier_rad_s);
      const double wk_pred = crank_speed(p, ws_pred, wc_pred);
      // Energy ledger: force work over the free update, impulse work over its own change
      // (both exact for the symplectic update: dKE = Q . (w0 + w1) / 2 h).
      s.rider_work_j += t_cyc * 0.5 * (wk0 + wk_pred) * h;
      s.mg1_work_j += t_mg1 * 0.5 * (ws0 + ws_pred) / kms * h;
      s.mg2_work_j += t_mg2 * 0.5 * (wc0 + wc_pred) * h;
      s.load_work_j -= t_smooth * 0.5 * (wc0 + wc_pred) * h;
      s.friction_work_j += impulse * 0.5 * (wc_pred + s.carrier_rad_s);
      s.chain_torque_nm = t_cyc - jk * (s.crank_rad_s - wk0) / h;
      if (rigid_chain) {
        s.chain_side = s.chain_torque_nm >= 0.0 ? 1 : -1;
      }
      s.sun_rad += h * s.sun_rad_s;
      s.carrier_rad += h * s.carrier_rad_s;
      const double ring = (1.0 + rho) * s.carrier_rad - rho * s.sun_rad;
      // Keep the gap exactly at its stop (no drift from rounding); zero when rigid.
      const double stop = rigid_chain ? 0.0 : static_cast<double>(s.chain_side) * half_gap_;
      s.crank_rad = crank0_rad_ + ring / krc + stop;
    }
  }
  if (!engaged) {
    // Slack chain: no ring torque, so by the ideal-gear torque relations (seed 002 sec.
    // 2.1.2, T_sun = rho T_ring, T_carrier = -(1 + rho) T_ring) sun and carrier are free.
    const double ws_pred = ws0 + h * (t_mg1 / kms) / m_sun_;
    const double wc_pred = wc0 + h * (t_mg2 - t_smooth) / j_carrier_;
    const double wk_pred = wk0 + h * t_cyc / jk;
    const double p_stick = -wc_pred * j_carrier_;
    const double p_max = friction_max * h;
    const double impulse = std::clamp(p_stick, -p_max, p_max);
    s.sun_rad_s = ws_pred;
    s.carrier_rad_s = std::fabs(p_stick) <= p_max ? 0.0 : wc_pred + impulse / j_carrier_;
    s.crank_rad_s = wk_pred;
    s.rider_work_j += t_cyc * 0.5 * (wk0 + wk_pred) * h;
    s.mg1_work_j += t_mg1 * 0.5 * (ws0 + ws_pred) / kms * h;
    s.mg2_work_j += t_mg2 * 0.5 * (wc0 + wc_pred) * h;
    s.load_work_j -= t_smooth * 0.5 * (wc0 + wc_pred) * h;
    s.friction_work_j += impulse * 0.5 * (wc_pred + s.carrier_rad_s);
    s.chain_torque_nm = 0.0;
    s.sun_rad += h * s.sun_rad_s;
    s.carrier_rad += h * s.carrier_rad_s;
    s.crank_rad += h * s.crank_rad_s;
    const double gap = chain_gap_rad();
    if (std::fabs(gap) >= half_gap_) {
      // The chain takes up: plastic impact along the gap direction. With the gap velocity
      // v_g = G w, G = (rho / K_rc, -(1 + rho) / K_rc, 1) in (sun, carrier, crank) and the
      // diagonal inertia D, the impulse lambda = -v_g / (G D^-1 G^T) conserves momentum in
      // every direction the chain does not constrain (docs/cvt-model.md).
      const int side = gap > 0.0 ? 1 : -1;
      const double gs = rho / krc;
      const double gc = -(1.0 + rho) / krc;
      const double vg = gs * s.sun_rad_s + gc * s.carrier_rad_s + s.crank_rad_s;
      if (static_cast<double>(side) * vg > 0.0) {
        const double w = gs * gs / m_sun_ + gc * gc / j_carrier_ + 1.0 / jk;
        const double lambda = -vg / w;
        s.sun_rad_s += gs * lambda / m_sun_;
        s.carrier_rad_s += gc * lambda / j_carrier_;
        s.crank_rad_s += lambda / jk;
      }
      s.chain_side = side;
      const double ring = (1.0 + rho) * s.carrier_rad - rho * s.sun_rad;
      s.crank_rad = crank0_rad_ + ring / krc + static_cast<double>(side) * half_gap_;
    }
  }
  s.distance_m += h * s.carrier_rad_s * p.wheel_radius_m;
}

}  // namespace ebike::cvt
