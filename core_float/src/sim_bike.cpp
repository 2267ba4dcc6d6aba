#include "ebike/sim/bike.hpp"

#include <cmath>

namespace ebike::sim {

double BikeParams::equivalent_mass_kg() const noexcept {
  const double rw2 = wheel_radius_m * wheel_radius_m;
  const double rp2 = pedal_wheel_radius_m * pedal_wheel_radius_m;
  return total_mass_kg() + wheel_inertia_kg_m2 / rw2 + pedal_wheel_inertia_kg_m2 / rp2 +
         motor.rotor_inertia_kg_m2 / rw2;
}

BikeParams ho_bike(double rider_mass_kg) noexcept {
  BikeParams p;  // the defaults are Ho Table 2
  p.rider_mass_kg = rider_mass_kg;
  p.bike_mass_kg = 25.0;
  p.wheel_radius_m = 0.35;
  p.pedal_wheel_radius_m = 0.35;
  // Rear hub motor: the chain and the motor drive the same wheel. Ho gives no separate wheel
  // inertia (its J_w of eq (10) is a lumped ½mR², see docs/models.md).
  p.wheel_inertia_kg_m2 = 0.0;
  p.pedal_wheel_inertia_kg_m2 = 0.0;
  // 44-tooth chainring, 14-tooth sprocket: the wheel gets 14/44 of the crank torque at 44/14
  // of its speed. Eq (3)'s ×44/14 on the torque is not energy-consistent (seed notes).
  p.crank_to_wheel_torque_ratio = 14.0 / 44.0;
  p.gravity_mps2 = 9.81;
  p.rolling_model = RollingModel::HoPressure;
  p.tire_pressure_psi = 32.0;
  p.air_density_kg_m3 = 1.2258;
  p.drag_coeff = 0.4;
  p.frontal_area_m2 = 0.645;
  p.motor = MotorParams{};
  p.motor.kind = MotorKind::FirstOrderLag;
  p.motor.max_torque_nm = 45.0;  // Ho Table 5
  return p;
}

BikeParams fan_giant_suede_e() noexcept {
  BikeParams p;
  p.rider_mass_kg = 65.0;  // Fan's check figure: 65 kg rider + 30 kg bike
  p.bike_mass_kg = 30.0;
  p.wheel_radius_m = 0.35;             // r_F: front hub motor
  p.pedal_wheel_radius_m = 0.30;       // r_R: chain-driven rear wheel
  p.wheel_inertia_kg_m2 = 0.28;        // I_F
  p.pedal_wheel_inertia_kg_m2 = 0.12;  // I_R
  // Not in Fan: a 36/18 climbing gear, so that the 74.6 W rider can hold the 3° hill inside
  // the 20-60 rpm cadence range of sec. 5.5.1 (docs/models.md).
  p.crank_to_wheel_torque_ratio = 0.5;
  p.gravity_mps2 = 9.81;
  p.rolling_model = RollingModel::StaticDynamic;
  p.static_rolling_coeff = 0.0029;
  p.dynamic_rolling_n_s_m = 0.1004;
  // Fan drops aero (eq 3.5); Ho's air values are kept so that wind scenarios work.
  p.air_density_kg_m3 = 1.2258;
  p.drag_coeff = 0.4;
  p.frontal_area_m2 = 0.645;
  MotorParams& m = p.motor;
  m.kind = MotorKind::FanVoltageDrive;
  m.resistance_ohm = 0.4;
  m.amplifier_gain = 10.0;
  m.torque_constant_nm_a = 0.258;
  m.back_emf_v_s_rad = 0.258;
  m.rotor_inertia_kg_m2 = 0.351;
  m.viscous_friction_nm_s_rad = 9.27e-3;
  m.input_min_v = 0.0;
  m.input_max_v = 5.0;
  m.bus_voltage_v = 36.0;
  m.hub_back_emf_v_s_rad = 36.0 / 23.0;
  m.max_torque_nm = m.torque_constant_nm_a * m.amplifier_gain * m.input_max_v / m.resistance_ohm;
  m.min_torque_nm = 0.0;
  m.efficiency = 250.0 / 290.0;  // Fan gives none; Chen's ratio
  return p;
}

BikeParams chen_el168() noexcept {
  BikeParams p;
  p.bike_mass_kg = 21.0;      // gross weight of the EL-168
  p.rider_mass_kg = 59.0;     // W = 80 kgf nominal (Chen sec. 2.4)
  p.wheel_radius_m = 0.1524;  // 12-inch wheel
  p.pedal_wheel_radius_m = 0.1524;
  p.wheel_inertia_kg_m2 = 0.0;  // Chen's I = 0.9 lumps the vehicle, docs/models.md
  p.pedal_wheel_inertia_kg_m2 = 0.0;
  p.crank_to_wheel_torque_ratio = 1.0;  // Chen's τ_m is already referred to the wheel
  p.gravity_mps2 = 9.8;
  p.rolling_model = RollingModel::ChenTire;
  p.contact_friction_coeff = 0.012;
  p.tire_width_m = 0.044;
  p.tire_pressure_pa = 60.0 * 6894.757;
  p.air_density_kg_m3 = 1.293;  // γ of eq (3) as a mass density, SI
  p.drag_coeff = 1.8;
  p.frontal_area_m2 = 0.35;
  p.motor = MotorParams{};
  p.motor.kind = MotorKind::FirstOrderLag;
  p.motor.max_torque_nm = 250.0 * 0.1524 / (20.0 / 3.6);  // τ_b,rate = 6.858 N·m
  p.motor.efficiency = 250.0 / 290.0;
  return p;
}

std::optional<BikeParams> bike_preset(std::string_view name) noexcept {
  if (name == "ho_70kg") return ho_bike(70.0);
  if (name == "ho_50kg") return ho_bike(50.0);
  if (name == "fan_giant_suede_e") return fan_giant_suede_e();
  if (name == "chen_el168") return chen_el168();
  return std::nullopt;
}

double ho_rolling_coefficient(double tire_pressure_psi, double speed_mps) noexcept {
  // Ho eq (5).
  return 0.0085 + 0.261 / tire_pressure_psi + 2.306e-5 * speed_mps * speed_mps / tire_pressure_psi;
}

double ho_wheel_inertia_kg_m2(const BikeParams& p) noexcept {
  // Ho eq (10).
  return 0.5 * p.total_mass_kg() * p.wheel_radius_m * p.wheel_radius_m;
}

double chen_tire_coefficient(const BikeParams& p) noexcept {
  // Chen eq (8) with W in N and P_r in Pa; f_rt = W / (2 w_r r_e P_r) from eq (7).
  const double weight_n = p.total_mass_kg() * p.gravity_mps2;
  return p.contact_friction_coeff +
         weight_n / (2.0 * p.tire_width_m * p.wheel_radius_m * p.tire_pressure_pa);
}

double fan_disturbance_n(const BikeParams& p, double slope_rad) noexcept {
  const double mg = p.total_mass_kg() * p.gravity_mps2;
  return -p.static_rolling_coeff * mg * std::cos(slope_rad) -
         mg * std::sin(slope_rad);  // Fan eq (3.4)
}

double rolling_force_n(const BikeParams& p, double speed_mps, double slope_rad) noexcept {
  return rolling_force_n_normal(p, speed_mps,
                                p.total_mass_kg() * p.gravity_mps2 * std::cos(slope_rad));
}

double rolling_force_n_normal(const BikeParams& p, double speed_mps, double normal_n) noexcept {
  switch (p.rolling_model) {
    case RollingModel::HoPressure:
      return normal_n * ho_rolling_coefficient(p.tire_pressure_psi, speed_mps);  // Ho eq (4)/R_w
    case RollingModel::StaticDynamic:
      return p.static_rolling_coeff * normal_n;  // Fan D_static-roll
    case RollingModel::ChenTire:
      return chen_tire_coefficient(p) * normal_n;  // Chen eq (8)/r, on the slope's normal load
  }
  return 0.0;
}

double viscous_rolling_force_n(const BikeParams& p, double speed_mps) noexcept {
  const double dynamic =
      p.rolling_model == RollingModel::StaticDynamic ? p.dynamic_rolling_n_s_m : 0.0;
  // Motor friction B·ω at the wheel: B·v/r² (Fan eq (3.14), B/r_F term).
  const double motor = p.motor.viscous_friction_nm_s_rad / (p.wheel_radius_m * p.wheel_radius_m);
  return (dynamic + motor) * speed_mps;
}

double aero_force_n(const BikeParams& p, double speed_mps, double headwind_mps) noexcept {
  const double v_air = speed_mps + headwind_mps;  // seed notes: relative air speed
  return 0.5 * p.air_density_kg_m3 * p.drag_coeff * p.frontal_area_m2 * v_air * std::abs(v_air);
}

double slope_force_n(const BikeParams& p, double slope_rad) noexcept {
  return p.total_mass_kg() * p.gravity_mps2 * std::sin(slope_rad);  // Ho eq (7)/R_w
}

Bike::Bike(const BikeParams& params, double initial_speed_mps) noexcept
    : params_(params),
      mass_eq_kg_(params.equivalent_mass_kg()),
      mg_n_(params.total_mass_kg() * params.gravity_mps2),
      aero_k_(0.5 * params.air_density_kg_m3 * params.drag_coeff * params.frontal_area_m2),
      viscous_k_((params.rolling_model == RollingModel::StaticDynamic ? params.dynamic_rolling_n_s_m
                                                                      : 0.0) +
                 params.motor.viscous_friction_nm_s_rad /
                     (params.wheel_radius_m * params.wheel_radius_m)),
      ho_rolling_c0_(0.0085 + 0.261 / params.tire_pressure_psi),
      rolling_coeff_(params.rolling_model == RollingModel::ChenTire ? chen_tire_coefficient(params)
                                                                    : params.static_rolling_coeff),
      normal_n_(mg_n_ * cos_slope_),
      slope_n_(mg_n_ * sin_slope_),
      speed_mps_(initial_speed_mps) {}

// Bike::step is inline in bike.hpp (per-tick path).

}  // namespace ebike::sim
