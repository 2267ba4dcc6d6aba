// The plant of the power-split CVT e-bike (seed 002): the drivetrain of drivetrain.hpp with
// chain freeplay, MG1 under a PI speed loop, MG2 under torque control, road load and friction.
//
// Conventions
// - Signs, frames and units as in ebike/cvt/drivetrain.hpp (positive = forward; torques at
//   the named shaft; load positive resisting).
// - Rate: step() advances one control tick dt_s (1 ms nominal) in `substeps` equal substeps
//   (15 by default = the 15 kHz of the motor MCUs, seed 002 sec. 4.8). Inputs are held over
//   the tick (zero-order hold); the MG1 PI loop and the MG2 torque lag run every substep.
// - Coordinates: theta_sun, theta_carrier (the generalised coordinates of drivetrain.hpp)
//   plus theta_crank. Chain freeplay: the gap g = theta_crank - crank0 - theta_ring / K_rc
//   lies in [-b/2, +b/2] (b = chain_freeplay_rad, at the crank). At +b/2 the chain drives
//   forward, at -b/2 backward (no freewheel: backpedalling drives the ring backwards). While
//   engaged the rigid 2-DOF model of drivetrain.hpp is integrated exactly as written; while
//   slack the ring carries no torque, so sun (+MG1), carrier (+wheels, mass) and crank (+legs)
//   are three free bodies. Engagement is a plastic impact; release happens when the chain
//   would have to pull. Derivation: docs/cvt-model.md.
// - Static rolling resistance and the rim brake are Coulomb friction on the carrier: solved
//   as a bounded impulse each substep, so a braked bike truly sticks.
// - Integration: semi-implicit (symplectic) Euler. step() never allocates, never throws, and
//   sanitises its inputs (non-finite -> 0, every input clamped to a physical bound), so no
//   NaN or unbounded value leaves the plant.
#pragma once

#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/signals.hpp"

#include <cstdint>

namespace ebike::cvt {

// MG1's speed loop (seed 002 sec. 3.3.4 / 4.7: MG1 speed-controlled by its MCU). The torque
// limit declines linearly with speed from the stall torque (the seed's ideal DC motor) and is
// further capped by the rated power: T_lim(w) = min(T_stall (1 - |w| / w_0), P / |w|). The
// command's torque cap (PlantInput::mg1_torque_limit_nm, from cvt::Command) lowers it further:
// the loop clamps to min(T_lim(w), cap), output and integrator (anti-windup), so a cap of 0
// leaves MG1 free and a later, larger cap starts from an integrator within the old cap.
struct Mg1Params {
  double stall_torque_nm = 12.0;         // estimate, docs/cvt-model.md
  double no_load_speed_rad_s = 418.879;  // 4000 rpm, estimate
  double max_speed_rad_s = 397.935;      // 95 % of no-load (seed 002 sec. 3.3.4)
  double kp_nm_per_rad_s = 0.9;          // PI speed loop, tuned for ~20 Hz when engaged
  double ki_nm_per_rad = 28.0;
};

// MG2: torque-controlled hub motor in the front wheel (acts on the carrier).
struct Mg2Params {
  double max_torque_nm = 40.0;      // estimate: geared 750 W hub motor
  double time_constant_s = 2.0e-3;  // current-loop lag
};

struct PlantParams {
  Mg1Params mg1;
  Mg2Params mg2;
  double chain_freeplay_rad = 0.035;  // b: total freeplay at the crank (2 deg), estimate
  int substeps = 15;
  double max_brake_force_n = 1500.0;  // clamp of the brake input
};

// Inputs held over one tick.
struct PlantInput {
  double cyclist_torque_nm = 0.0;  // at the crank
  double mg1_speed_target_rad_s = 0.0;
  double mg2_torque_target_nm = 0.0;
  double mg1_torque_limit_nm = kMg1TorqueNoCapNm;  // cap of the MG1 loop (signals.hpp Command)
  double gradient_rad = 0.0;
  double headwind_mps = 0.0;
  double brake_force_n = 0.0;  // friction force at the tyre, >= 0
};

// Initial condition: bike speed and cadence; MG1 speed follows from Willis.
struct PlantInitial {
  double speed_mps = 0.0;
  double crank_rad_s = 0.0;
  double crank_angle_rad = 0.0;  // absolute crank angle at t = 0 (0 = top dead centre)
  double chain_gap_rad = 0.0;    // initial gap, clamped to [-b/2, b/2]; +b/2 = driving
  double mg1_torque_nm = 0.0;    // preload of the MG1 PI integrator (a cruise start)
};

// The full plant state, readable by the simulator and tests.
struct PlantState {
  double sun_rad = 0.0, carrier_rad = 0.0, crank_rad = 0.0;
  double sun_rad_s = 0.0, carrier_rad_s = 0.0, crank_rad_s = 0.0;
  double mg1_torque_nm = 0.0;  // produced at the MG1 shaft (after the limits)
  double mg2_torque_nm = 0.0;  // produced at the wheel
  double mg1_integrator_nm = 0.0;
  double mg1_limit_speed_rad_s = 0.0;  // MG1 speed at which the last substep's limit was taken
  double chain_torque_nm = 0.0;  // transmitted at the crank (>0 driving forward), last substep
  int chain_side = 0;            // +1 engaged forward, -1 engaged backward, 0 slack
  double distance_m = 0.0;
  // Energy ledger (integrated every substep): work done by each source on the drivetrain.
  double rider_work_j = 0.0;
  double mg1_work_j = 0.0;
  double mg2_work_j = 0.0;
  double load_work_j = 0.0;      // work of the smooth load (negative when resisting)
  double friction_work_j = 0.0;  // static rolling + brake (<= 0)
};

// The MG1 torque limit at a given MG1 speed.
double mg1_torque_limit_nm(const Mg1Params& p, double mg1_rad_s) noexcept;
// The MG2 torque limit at a given wheel speed (rated power cap).
double mg2_torque_limit_nm(const DrivetrainParams& d, const Mg2Params& p,
                           double wheel_rad_s) noexcept;

class Plant {
 public:
  Plant(const DrivetrainParams& drivetrain, const PlantParams& params) noexcept;

  void reset(const PlantInitial& initial) noexcept;
  // Advance one tick of dt_s (clamped to (0, 0.1] s).
  void step(const PlantInput& input, double dt_s) noexcept;

  const PlantState& state() const noexcept { return state_; }
  const DrivetrainParams& drivetrain() const noexcept { return drivetrain_; }
  const PlantParams& params() const noexcept { return params_; }

  // Derived true quantities.
  double mg1_speed_rad_s() const noexcept { return mg1_speed(drivetrain_, state_.sun_rad_s); }
  double mg1_angle_rad() const noexcept { return state_.sun_rad / drivetrain_.k_mg1_sun; }
  double bike_speed_mps() const noexcept {
    return state_.carrier_rad_s * drivetrain_.wheel_radius_m;
  }
  // Gap g of the chain (see the header comment), at the crank.
  double chain_gap_rad() const noexcept;
  // Total kinetic energy of the three bodies (equals kinetic_energy_j() while engaged).
  double kinetic_energy_j() const noexcept;

 private:
  // What stays constant over a tick, computed once per tick (no trig or exp per substep).
  struct TickConstants {
    double h = 0.0;
    double mg2_lag = 0.0;          // exp(-h / tau_mg2)
    double gravity_nm = 0.0;       // r m g sin(alpha)
    double viscous_nm_s = 0.0;     // r c_w cos(alpha) r: viscous torque per rad/s of the wheel
    double aero_coeff = 0.0;       // r 0.5 c_x A rho_air: aero torque per (m/s)^2 of air speed
    double friction_max_nm = 0.0;  // static rolling + brake, Coulomb bound
  };
  void substep(const PlantInput& in, const TickConstants& k) noexcept;
  double mg1_pi(double target_rad_s, double cap_nm, double h) noexcept;

  DrivetrainParams drivetrain_;
  PlantParams params_;
  PlantState state_;
  double crank0_rad_ = 0.0;  // crank angle when sun and carrier angles are zero, gap zero
  // Constants precomputed at construction.
  double m_sun_ = 0.0;      // J_mg1 / K_ms^2: sun-side inertia alone
  double j_carrier_ = 0.0;  // wheels + translating mass
  double half_gap_ = 0.0;
  MassMatrix m_{};                                  // rigid mass matrix
  double inv11_ = 0.0, inv12_ = 0.0, inv22_ = 0.0;  // its inverse
};

// The input as the plant uses it: non-finite fields -> 0, everything clamped to the bounds
// documented in docs/cvt-model.md (speed target to +-max_speed_rad_s, MG2 target to
// +-max_torque_nm, MG1 torque cap to [0, kMg1TorqueNoCapNm] (NaN, inf or negative -> 0: free),
// gradient to +-0.6 rad, |headwind| <= 50 m/s, |rider| <= 500 N m, brake to
// [0, max_brake_force_n]).
PlantInput sanitised(const PlantParams& p, const PlantInput& in) noexcept;

}  // namespace ebike::cvt
