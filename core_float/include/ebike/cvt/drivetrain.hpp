// The power-split CVT drivetrain of Heidbuchel (seed 002): parameters, kinematics and the
// rigid 2-DOF dynamics shared by the plant (ebike/cvt/plant.hpp) and the estimator's process
// model (ebike/cvt/ekf.hpp), so that the two cannot drift apart.
//
// Conventions
// - Prototype layout (seed 002 sec. 4.1): crank -> chain -> ring gear; MG1 -> belt -> sun gear;
//   planet carrier = rear wheel; MG2 in the front wheel hub, treated as acting on the wheel
//   (both wheels have the same radius and roll without slip).
// - Generalised coordinates q = (theta_sun, theta_carrier) [rad]; every other angle follows:
//   Willis (seed 002 sec. 2.1.2, seed-notes): w_ring + rho*w_sun - (1+rho)*w_carrier = 0,
//   w_ring = K_ring,crank * w_crank, w_sun = K_MG1,sun * w_MG1, w_carrier = w_wheel.
//   (The printed crank-angle equation with (1 + 2 rho) contradicts this; seed-notes says use
//   (1 + rho).)
// - Signs: positive speeds and torques drive the bike forward; the rider's crank torque is
//   positive when pedalling forward; load_torque_nm is positive when it resists motion.
// - SI units throughout; doubles (float core only: the fixed estimator precomputes what it
//   needs from these on the host).
//
// Dynamics (Lagrange, derivation in docs/cvt-model.md): kinetic energy
//   T = 1/2 J_mg1 w_mg1^2 + 1/2 J_crank w_crank^2 + 1/2 J_carrier w_carrier^2
// with w_mg1 = w_sun / K_ms and w_crank = ((1+rho) w_carrier - rho w_sun) / K_rc gives the
// constant mass matrix M q'' = Q, and the virtual work of the three drive torques and the load
// gives the generalised forces
//   Q_sun     = T_mg1 / K_ms - rho / K_rc * T_cyc
//   Q_carrier = (1+rho) / K_rc * T_cyc + T_mg2 - T_load.
// At steady state (q'' = 0, no load on the sun) T_mg1 = K_ms * rho / K_rc * T_cyc: MG1 feels the
// rider's torque, which is what lets the estimator do without a torque sensor (sec. 2.1.2).
#pragma once

#include <array>
#include <cmath>

namespace ebike::cvt {

struct DrivetrainParams {
  // --- Gears (seed 002 sec. 4.1; checked against K_crank,wheel in tests/cvt) ---
  double rho = 0.34;                  // r_sun / r_ring
  double k_ring_crank = 21.0 / 52.0;  // w_ring = k_ring_crank * w_crank (chain)
  double k_mg1_sun = 0.27;            // w_sun = k_mg1_sun * w_mg1 (belt)
  // --- Inertias (not in the seed: documented estimates, docs/cvt-model.md) ---
  double j_mg1_kgm2 = 4.0e-4;   // MG1 rotor + belt pulley, at the MG1 shaft
  double j_crank_kgm2 = 0.15;   // cranks, chainring and the rider's legs, at the crank
  double j_wheels_kgm2 = 0.25;  // both wheels + MG2 rotor, at the wheel (= carrier)
  // --- Bike + rider (Wilberts' load, seed 002 sec. 2.1.1) ---
  double mass_kg = 100.0;        // bike + rider
  double wheel_radius_m = 0.35;  // 28" wheel
  double gravity_mps2 = 9.81;
  double c_rolling = 0.006;                 // static rolling coefficient c_r
  double c_rolling_viscous_ns_per_m = 0.3;  // viscous rolling, N per m/s
  double cx_area_m2 = 0.5;                  // c_x * A_front
  double air_density_kgpm3 = 1.2;
  // --- Motors (seed 002 sec. 4.2: two 750 W BLDC motors) ---
  double mg1_rated_power_w = 750.0;
  double mg2_rated_power_w = 750.0;
  bool mg2_fitted = true;  // the roller-stand variant (sec. 4.3) has no MG2
};

// The crank-to-wheel speed ratio for a given MG1 speed and cadence: w_wheel / w_crank.
// Seed 002 sec. 4.1: 0.105 / 0.301 / 0.497 at MG1 = -200 / 0 / +200 rpm, 70 rpm cadence.
constexpr double crank_to_wheel_ratio(const DrivetrainParams& p, double mg1_rad_s,
                                      double crank_rad_s) noexcept {
  const double ring = p.k_ring_crank * crank_rad_s;
  const double sun = p.k_mg1_sun * mg1_rad_s;
  return (ring + p.rho * sun) / ((1.0 + p.rho) * crank_rad_s);
}

// The "electronic freewheel" (crank still): Willis with w_ring = 0 gives rho w_sun =
// (1 + rho) w_carrier, so w_mg1 = (1 + rho) / (rho K_ms) w_wheel. The same factor refers an MG1
// torque to the wheel: with massless gears T_carrier = -(1 + rho) T_ring and T_sun = rho T_ring
// (seed 002 sec. 2.1.2), so the gear set puts (1 + rho) / rho T_sun = (1 + rho) / (rho K_ms)
// T_mg1 on the wheel. 14.6 for the prototype.
constexpr double freewheel_mg1_per_wheel(const DrivetrainParams& p) noexcept {
  return (1.0 + p.rho) / (p.rho * p.k_mg1_sun);
}

// Derived speeds from the generalised speeds (w_sun, w_carrier).
constexpr double ring_speed(const DrivetrainParams& p, double sun, double carrier) noexcept {
  return (1.0 + p.rho) * carrier - p.rho * sun;
}
constexpr double crank_speed(const DrivetrainParams& p, double sun, double carrier) noexcept {
  return ring_speed(p, sun, carrier) / p.k_ring_crank;
}
constexpr double mg1_speed(const DrivetrainParams& p, double sun) noexcept {
  return sun / p.k_mg1_sun;
}
// The same relations hold for angles (integrate the speeds from a common zero).

// Inertia on the carrier: both wheels plus the translating mass of bike and rider.
constexpr double carrier_inertia_kgm2(const DrivetrainParams& p) noexcept {
  return p.j_wheels_kgm2 + p.mass_kg * p.wheel_radius_m * p.wheel_radius_m;
}

// The constant, symmetric positive-definite mass matrix in (theta_sun, theta_carrier).
struct MassMatrix {
  double m11 = 0.0, m12 = 0.0, m22 = 0.0;
};
constexpr MassMatrix mass_matrix(const DrivetrainParams& p) noexcept {
  const double c = p.j_crank_kgm2 / (p.k_ring_crank * p.k_ring_crank);
  return MassMatrix{p.j_mg1_kgm2 / (p.k_mg1_sun * p.k_mg1_sun) + c * p.rho * p.rho,
                    -c * p.rho * (1.0 + p.rho),
                    carrier_inertia_kgm2(p) + c * (1.0 + p.rho) * (1.0 + p.rho)};
}

struct DriveTorques {
  double mg1_nm = 0.0;      // at the MG1 shaft
  double cyclist_nm = 0.0;  // at the crank
  double mg2_nm = 0.0;      // at the front wheel (acts on the carrier coordinate)
  double load_nm = 0.0;     // road load at the wheel, positive resisting
};

constexpr std::array<double, 2> generalised_forces(const DrivetrainParams& p,
                                                   const DriveTorques& t) noexcept {
  return {t.mg1_nm / p.k_mg1_sun - p.rho / p.k_ring_crank * t.cyclist_nm,
          (1.0 + p.rho) / p.k_ring_crank * t.cyclist_nm + t.mg2_nm - t.load_nm};
}

// (alpha_sun, alpha_carrier) = M^-1 Q.
constexpr std::array<double, 2> accelerations(const DrivetrainParams& p,
                                              const DriveTorques& t) noexcept {
  const MassMatrix m = mass_matrix(p);
  const auto q = generalised_forces(p, t);
  const double det = m.m11 * m.m22 - m.m12 * m.m12;
  return {(m.m22 * q[0] - m.m12 * q[1]) / det, (m.m11 * q[1] - m.m12 * q[0]) / det};
}

// Wilberts' road load at the wheel (seed 002 sec. 2.1.1), split into its parts so that the
// plant can treat the static rolling term as Coulomb friction (it sticks at rest) while the
// estimator uses the smooth total below. All terms are torques at the wheel, positive
// resisting forward motion; gradient_rad positive uphill; headwind_mps positive against the
// rider (air speed = speed + headwind).
struct RoadLoad {
  double gravity_nm = 0.0;          // r_w * m g sin(alpha)
  double rolling_static_nm = 0.0;   // magnitude r_w * m g c_r cos(alpha), opposes motion
  double rolling_viscous_nm = 0.0;  // r_w * c_w v cos(alpha)
  double aero_nm = 0.0;             // r_w * 0.5 c_x A rho v_air |v_air|
};
inline RoadLoad road_load(const DrivetrainParams& p, double speed_mps, double gradient_rad,
                          double headwind_mps = 0.0) noexcept {
  const double mg = p.mass_kg * p.gravity_mps2;
  const double cos_a = std::cos(gradient_rad);
  const double air_mps = speed_mps + headwind_mps;
  RoadLoad l;
  l.gravity_nm = mg * std::sin(gradient_rad) * p.wheel_radius_m;
  l.rolling_static_nm = mg * cos_a * p.c_rolling * p.wheel_radius_m;
  // Seed 002 sec. 2.1.1: F_fv = c_w v cos(alpha).
  l.rolling_viscous_nm = p.c_rolling_viscous_ns_per_m * speed_mps * cos_a * p.wheel_radius_m;
  l.aero_nm =
      0.5 * p.air_density_kgpm3 * p.cx_area_m2 * air_mps * std::fabs(air_mps) * p.wheel_radius_m;
  return l;
}

// The smooth total load: the static rolling term takes the sign of the speed and fades
// linearly within +-static_band_mps, so the load is continuous (the estimator differentiates
// it) and a bike at rest is not pushed backwards.
inline double load_torque_nm(const DrivetrainParams& p, double speed_mps, double gradient_rad,
                             double static_band_mps = 0.05) noexcept {
  const RoadLoad l = road_load(p, speed_mps, gradient_rad);
  const double s = std::fmax(-1.0, std::fmin(1.0, speed_mps / static_band_mps));
  return l.gravity_nm + l.rolling_static_nm * s + l.rolling_viscous_nm + l.aero_nm;
}

// Kinetic energy of the rigid drivetrain (chain taut): 1/2 q'^T M q'. The plant and the tests
// use it to check that the integration conserves energy.
constexpr double kinetic_energy_j(const DrivetrainParams& p, double sun, double carrier) noexcept {
  const MassMatrix m = mass_matrix(p);
  return 0.5 * (m.m11 * sun * sun + 2.0 * m.m12 * sun * carrier + m.m22 * carrier * carrier);
}

}  // namespace ebike::cvt
