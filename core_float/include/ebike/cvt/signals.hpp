// The signals that cross the CVT controller's boundary (seed 002 sec. 4-5): what the sensors
// and the motor MCUs report each tick, what the estimator hands the control law, and what the
// control law commands. Shared by the plant (ebike/cvt/plant.hpp), the estimator
// (ebike/cvt/ekf.hpp), the control law (ebike/cvt/control.hpp) and their fixed twins, which
// mirror these structs with Q formats.
//
// Conventions
// - SI units, doubles; signs as in ebike/cvt/drivetrain.hpp (positive = forward).
// - Angles are measured (wrapped) sensor angles in [0, 2*pi): the estimator unwraps them
//   (seed 002 sec. 5.4). Speeds and torques are at the named shaft.
// - Rate: one sample per control tick (1 kHz; the motor MCUs run at 15 kHz and report their
//   latest estimate).
#pragma once

#include <cstdint>

namespace ebike::cvt {

// One tick of measurements (seed 002 sec. 5.1: the Kalman filter's measurement vector).
struct Measurement {
  double crank_angle_rad = 0.0;  // crank position sensor, 100 steps per turn, wrapped
  double mg1_angle_rad = 0.0;    // MG1 Hall position, 48 steps per turn, wrapped
  double mg1_speed_rad_s = 0.0;  // MG1 speed as the sensorless (FAST) estimator reports it
  double mg1_torque_nm = 0.0;    // MG1 torque as the sensorless estimator reports it
  double mg2_torque_nm = 0.0;    // MG2 torque (valid only when mg2_valid)
  bool mg2_valid = false;        // false on the MG2-less variant (seed 002 sec. 4.3)
  double dt_s = 1.0e-3;
};

// Estimator modes of seed 002 sec. 5.3.
enum class EstimatorMode : std::uint8_t { kStandstill, kConstantTorque, kSine };

// What the estimator hands the control law.
struct Estimate {
  double cyclist_torque_nm = 0.0;  // instantaneous rider torque at the crank
  double cyclist_offset_nm = 0.0;  // T_cyc,offset
  double cyclist_max_nm = 0.0;     // T_cyc,max
  double cyclist_phase_rad = 0.0;  // phi
  double crank_angle_rad = 0.0;    // unwrapped
  double crank_speed_rad_s = 0.0;
  double wheel_speed_rad_s = 0.0;  // = carrier speed
  double bike_speed_mps = 0.0;
  double mg1_speed_rad_s = 0.0;
  double gradient_rad = 0.0;  // alpha_eq, equivalent gradient
  EstimatorMode mode = EstimatorMode::kStandstill;
  bool valid = false;            // false until converged, or after a filter fault
  std::uint32_t fault_bits = 0;  // the estimator's own fault word (ebike/cvt/ekf.hpp)
};

// MG1 torque cap meaning "no cap beyond MG1's own limit": above any MG1 torque limit (the
// plant's stall torque is 12 N·m) and equal to the 250 N·m torque bound of these signals.
inline constexpr double kMg1TorqueNoCapNm = 250.0;

// What the control law commands (seed 002 sec. 3.3 / 4: MG1 speed-controlled, MG2
// torque-controlled) and what the CVT limiter (ebike/cvt/limiter.hpp) sends to the motors.
struct Command {
  double mg1_speed_target_rad_s = 0.0;
  double mg2_torque_target_nm = 0.0;
  // Torque cap of MG1's PI speed loop, magnitude at the MG1 shaft: the motor MCU clamps its
  // torque to min(its own limit, this cap), with anti-windup on the clamp; <= 0 (or NaN) = no
  // torque at all (MG1 free). Laws do not set it and the limiter ignores what a law writes
  // there: CvtLimiter::step() always sets it (docs/cvt-control.md "CVT safety limiter").
  // The default, no cap, keeps a Command that never passed a limiter (tests driving the
  // simulator directly with a law) as it was before the cap existed.
  double mg1_torque_limit_nm = kMg1TorqueNoCapNm;
};

}  // namespace ebike::cvt
