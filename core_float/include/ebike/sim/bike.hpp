// Longitudinal model of a hub-motor e-bike: one degree of freedom along the road.
//
// Conventions
// - Frame: x along the road, positive forward; speed_mps > 0 when moving forward.
// - Signs: drive forces positive forward. Loads are reported as forces opposing forward motion
//   (positive = resisting): rolling and brake act against the motion (Coulomb-like, they can
//   stop the bike but never push a stopped bike), aero can be negative with a tailwind, slope
//   is positive uphill (slope_rad > 0).
// - Wind: headwind_mps > 0 blows against the rider. v_air = v + v_headwind and
//   F_aero = ½ρC_dA·v_air·|v_air| (seed notes; Ho eq (6) labels contradict its signs).
// - Wheels: "wheel" is the hub-motor wheel (radius wheel_radius_m, carries the speed sensor);
//   the chain drives the pedal wheel (pedal_wheel_radius_m). Ho and Chen: the same wheel.
// - Drivetrain: crank_to_wheel_torque_ratio = pedal-wheel torque / crank torque
//   (= sprocket teeth / chainring teeth); an engaged crank turns at ω_pedal_wheel × ratio.
// - Units: SI. Rate: step(dt_s) with a fixed dt (1 ms default). Integration: explicit Euler on
//   the speed, v_{n+1} = v_n + a(v_n)·dt, trapezoid on the position, x_{n+1} = x_n +
//   ½(v_n + v_{n+1})·dt, so that Σ F·Δx equals ΔKE exactly. step() never allocates.
#pragma once

#include "ebike/sim/motor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string_view>

namespace ebike::sim {

enum class RollingModel {
  HoPressure,     // Ho eqs (4)-(5): K_roll(P_T [psi], v) · m g cos θ
  StaticDynamic,  // Fan eq (3.2): C_sr m g cos α (Coulomb) + C_dr v (viscous)
  ChenTire,       // Chen eq (8) in SI: W (f_rc + W / (2 w_r r_e P_r))
};

struct BikeParams {
  double rider_mass_kg = 70.0;
  double bike_mass_kg = 25.0;
  double wheel_radius_m = 0.35;
  double pedal_wheel_radius_m = 0.35;
  double wheel_inertia_kg_m2 = 0.0;        // hub-motor wheel
  double pedal_wheel_inertia_kg_m2 = 0.0;  // chain-driven wheel (if it is another wheel)
  double crank_to_wheel_torque_ratio = 14.0 / 44.0;
  double gravity_mps2 = 9.81;
  RollingModel rolling_model = RollingModel::HoPressure;
  double tire_pressure_psi = 32.0;            // Ho Table 2
  double static_rolling_coeff = 0.0029;       // Fan C_sr
  double dynamic_rolling_n_s_m = 0.1004;      // Fan C_dr
  double contact_friction_coeff = 0.012;      // Chen f_rc
  double tire_width_m = 0.044;                // Chen w_r
  double tire_pressure_pa = 60.0 * 6894.757;  // Chen P_r = 60 psi
  double air_density_kg_m3 = 1.2258;
  double drag_coeff = 0.4;
  double frontal_area_m2 = 0.645;
  double max_brake_force_n = 500.0;  // rider's brakes, Coulomb-like
  MotorParams motor{};

  [[nodiscard]] double total_mass_kg() const noexcept { return rider_mass_kg + bike_mass_kg; }
  // m + I_w/r_w² + I_p/r_p² + J_motor/r_w² (Fan eq (3.2)/(3.14)).
  [[nodiscard]] double equivalent_mass_kg() const noexcept;
};

// Presets: "ho_70kg", "ho_50kg" (Ho Table 2), "fan_giant_suede_e" (Fan Tables 3.2, 3.3),
// "chen_el168" (Chen sec. 2, nomenclature). nullopt for an unknown name.
[[nodiscard]] std::optional<BikeParams> bike_preset(std::string_view name) noexcept;
[[nodiscard]] BikeParams ho_bike(double rider_mass_kg) noexcept;
[[nodiscard]] BikeParams fan_giant_suede_e() noexcept;
[[nodiscard]] BikeParams chen_el168() noexcept;

// Ho eq (5): rolling coefficient with P_T in psi as printed, v = ω_w R_w in m/s.
[[nodiscard]] double ho_rolling_coefficient(double tire_pressure_psi, double speed_mps) noexcept;
// Ho eq (10): J_w = ½(M_e + M_c)R_w² [kg·m²]. Reported only; see docs/models.md.
[[nodiscard]] double ho_wheel_inertia_kg_m2(const BikeParams& p) noexcept;
// Chen eq (8) total tire coefficient f_rc + f_rt, SI (W in N, P_r in Pa).
[[nodiscard]] double chen_tire_coefficient(const BikeParams& p) noexcept;
// Fan eq (3.4): d = −C_sr m g cos α − m g sin α [N].
[[nodiscard]] double fan_disturbance_n(const BikeParams& p, double slope_rad) noexcept;

// Coulomb part of the rolling resistance (magnitude ≥ 0, opposes motion).
[[nodiscard]] double rolling_force_n(const BikeParams& p, double speed_mps,
                                     double slope_rad) noexcept;
// The same for a given normal force m g cos θ [N].
[[nodiscard]] double rolling_force_n_normal(const BikeParams& p, double speed_mps,
                                            double normal_n) noexcept;
// Viscous part (Fan's C_dr·v), signed with v.
[[nodiscard]] double viscous_rolling_force_n(const BikeParams& p, double speed_mps) noexcept;
// Aero drag, positive when it resists forward motion.
[[nodiscard]] double aero_force_n(const BikeParams& p, double speed_mps,
                                  double headwind_mps) noexcept;
// Gravity along the road, positive uphill.
[[nodiscard]] double slope_force_n(const BikeParams& p, double slope_rad) noexcept;

struct BikeInputs {
  double rider_force_n = 0.0;  // at the pedal-wheel contact patch
  double motor_force_n = 0.0;  // hub torque / wheel radius
  double brake_force_n = 0.0;  // requested brake magnitude (≥ 0)
  double slope_rad = 0.0;
  double headwind_mps = 0.0;
};

struct BikeLoads {
  double rolling_n = 0.0;  // Coulomb part actually applied (≤ magnitude when stuck)
  double viscous_n = 0.0;  // dynamic rolling + motor friction
  double aero_n = 0.0;
  double slope_n = 0.0;
  double brake_n = 0.0;
};

// Work done on the bike by each force since the start, W = Σ F · v_mid · dt with
// v_mid = (v_n + v_{n+1})/2, so that Σ works = ΔKE exactly while the bike does not stop.
struct BikeEnergy {
  double rider_work_j = 0.0;
  double motor_work_j = 0.0;
  double rolling_loss_j = 0.0;
  double viscous_loss_j = 0.0;
  double aero_loss_j = 0.0;  // negative when a tailwind pushed
  double potential_gain_j = 0.0;
  double brake_loss_j = 0.0;
};

class Bike {
 public:
  explicit Bike(const BikeParams& params, double initial_speed_mps = 0.0) noexcept;

  void step(const BikeInputs& in, double dt_s) noexcept;

  [[nodiscard]] double speed_mps() const noexcept { return speed_mps_; }
  [[nodiscard]] double distance_m() const noexcept { return distance_m_; }
  // (v_{n+1} − v_n)/dt of the last step, divided on demand (it is not needed per tick).
  [[nodiscard]] double accel_mps2() const noexcept { return last_dv_mps_ / last_dt_s_; }
  [[nodiscard]] double wheel_speed_rad_s() const noexcept {
    return speed_mps_ / params_.wheel_radius_m;
  }
  [[nodiscard]] double wheel_accel_rad_s2() const noexcept {
    return accel_mps2() / params_.wheel_radius_m;
  }
  [[nodiscard]] double pedal_wheel_speed_rad_s() const noexcept {
    return speed_mps_ / params_.pedal_wheel_radius_m;
  }
  // Unwrapped angle of the hub-motor wheel (what its Hall sensors and encoder see).
  [[nodiscard]] double wheel_angle_rad() const noexcept {
    return distance_m_ / params_.wheel_radius_m;
  }
  [[nodiscard]] double kinetic_energy_j() const noexcept {
    return 0.5 * mass_eq_kg_ * speed_mps_ * speed_mps_;
  }
  [[nodiscard]] const BikeLoads& loads() const noexcept { return loads_; }
  [[nodiscard]] const BikeEnergy& energy() const noexcept { return energy_; }
  [[nodiscard]] const BikeParams& params() const noexcept { return params_; }

 private:
  void update_slope(double slope_rad) noexcept;

  BikeParams params_;
  double mass_eq_kg_;
  // Per-tick constants, computed once from params_ with the same expressions (so the same
  // doubles) as the free functions above evaluate every call.
  double mg_n_;           // total mass × g
  double aero_k_;         // ½·ρ·C_d·A, as aero_force_n() groups it
  double viscous_k_;      // dynamic rolling + motor B/r², as viscous_rolling_force_n()
  double ho_rolling_c0_;  // 0.0085 + 0.261/P_T, the speed-free part of Ho eq (5)
  double rolling_coeff_;  // StaticDynamic and ChenTire: the whole (speed-free) coefficient
  // The slope changes rarely; its trigonometry and the forces that depend on it alone are
  // recomputed only when it does.
  double slope_cached_rad_ = 0.0;
  double cos_slope_ = 1.0;
  double sin_slope_ = 0.0;
  double normal_n_;  // m g cos θ
  double slope_n_;   // m g sin θ  (= slope_force_n())
  double speed_mps_;
  double distance_m_ = 0.0;
  double last_dv_mps_ = 0.0;
  double last_dt_s_ = 1.0;
  BikeLoads loads_{};
  BikeEnergy energy_{};
};

// Inline: called once per simulator tick, so that it is inlined into Simulator::step. The
// arithmetic is that of the free functions above, term by term in the same order.
inline void Bike::update_slope(double slope_rad) noexcept {
  slope_cached_rad_ = slope_rad;
  cos_slope_ = std::cos(slope_rad);
  sin_slope_ = std::sin(slope_rad);
  normal_n_ = mg_n_ * cos_slope_;
  slope_n_ = mg_n_ * sin_slope_;
}

inline void Bike::step(const BikeInputs& in, double dt_s) noexcept {
  // Below this speed the bike counts as stopped and the Coulomb forces act as static friction.
  constexpr double kStoppedMps = 1e-9;
  const double v0 = speed_mps_;
  if (in.slope_rad != slope_cached_rad_) update_slope(in.slope_rad);
  const double v_air = v0 + in.headwind_mps;              // seed notes: relative air speed
  const double aero = aero_k_ * v_air * std::abs(v_air);  // = aero_force_n()
  const double slope = slope_n_;                          // = slope_force_n()
  const double viscous = viscous_k_ * v0;                 // = viscous_rolling_force_n()
  // Forces that do not depend on the direction of motion.
  const double free_n = in.rider_force_n + in.motor_force_n - aero - slope - viscous;
  // Coulomb forces: rolling and brakes oppose the motion; at rest they hold up to their size.
  // = rolling_force_n_normal(params_, v0, m g cos θ)
  const double rolling =
      params_.rolling_model == RollingModel::HoPressure
          ? normal_n_ * (ho_rolling_c0_ + 2.306e-5 * v0 * v0 / params_.tire_pressure_psi)
          : rolling_coeff_ * normal_n_;
  const double brake_n = std::max(0.0, in.brake_force_n);
  const double coulomb_n = rolling + brake_n;
  // Without a brake force coulomb_n is rolling itself and rolling/coulomb_n is exactly 1.
  const double roll_share =
      coulomb_n > 0.0 ? (brake_n == 0.0 && rolling < std::numeric_limits<double>::infinity()
                             ? 1.0
                             : rolling / coulomb_n)
                      : 0.0;

  double net_n = 0.0;
  double coulomb_applied_n = 0.0;  // signed, in the direction of the force
  // Two flags, not one and its negation: a NaN speed is neither stopped nor moving here.
  const bool stopped = std::abs(v0) <= kStoppedMps;
  const bool moving = std::abs(v0) > kStoppedMps;
  const bool held = std::abs(free_n) <= coulomb_n;
  if (stopped) {
    if (held) {
      coulomb_applied_n = -free_n;  // static friction: stays put, never pushes
    } else {
      coulomb_applied_n = -std::copysign(coulomb_n, free_n);
    }
  } else {
    coulomb_applied_n = -std::copysign(coulomb_n, v0);
  }
  net_n = free_n + coulomb_applied_n;

  double v1 = v0 + dt_s * net_n / mass_eq_kg_;
  // Friction can bring the bike to rest but not through zero: stop at zero for this tick.
  if (moving && (v1 > 0.0) != (v0 > 0.0) && held) v1 = 0.0;
  if (!moving && held) v1 = 0.0;

  last_dv_mps_ = v1 - v0;
  last_dt_s_ = dt_s;
  const double v_mid = 0.5 * (v0 + v1);
  const double ds = v_mid * dt_s;  // semi-implicit position would be v1·dt; the mid-point keeps
                                   // the work bookkeeping exact and differs by O(dt²)
  speed_mps_ = v1;
  distance_m_ += ds;

  loads_.rolling_n = -coulomb_applied_n * roll_share;
  loads_.brake_n = -coulomb_applied_n * (1.0 - roll_share);
  loads_.viscous_n = viscous;
  loads_.aero_n = aero;
  loads_.slope_n = slope;

  energy_.rider_work_j += in.rider_force_n * ds;
  energy_.motor_work_j += in.motor_force_n * ds;
  energy_.rolling_loss_j += loads_.rolling_n * ds;
  energy_.brake_loss_j += loads_.brake_n * ds;
  energy_.viscous_loss_j += viscous * ds;
  energy_.aero_loss_j += aero * ds;
  energy_.potential_gain_j += slope * ds;
}

}  // namespace ebike::sim
