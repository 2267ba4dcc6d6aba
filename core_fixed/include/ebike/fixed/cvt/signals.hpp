// Q-format mirrors of the CVT signal structs (ebike/cvt/signals.hpp, seed 002 sec. 4-5): what
// the sensors report each tick, what the fixed estimator hands the fixed control law, and what
// that law commands. Field for field the same as the float structs, so that the host converter
// (ebike/fixed/host/cvt_control_convert.hpp) is a one-to-one map.
//
// Conventions
// - Signs as in ebike/cvt/drivetrain.hpp: positive speeds and torques drive the bike forward.
// - Formats (chosen from the physical ranges; one LSB in brackets):
//   - torques Q8_23: +-256 N·m [1.2e-7 N·m] (rider <= 150 N·m standing, motors <= 80 N·m);
//   - crank / wheel speeds Q8_23: +-256 rad/s [1.2e-7 rad/s] (crank <= 20, wheel <= 60 rad/s);
//   - bike speed Q8_23: +-256 m/s;
//   - MG1 speed MotorSpeed = Q12_19: +-4096 rad/s [1.9e-6 rad/s] (MG1 runs up to ~4000 rpm =
//     419 rad/s, which Q8_23 cannot hold);
//   - torque rate TorqueRate = Q12_19: +-4096 N·m/s (seed 002 sec. 5.2: <= 500 N·m/s);
//   - MG1 torque cap (Command) Torque = Q8_23: the limiter's caps are <= 12 N·m, "no cap" 250;
//   - gradient Q2_29: +-4 rad; phase Q3_28: +-8 rad (the estimator keeps phi within +-pi);
//   - angles BinaryAngle (one turn = 2^32): the wrapped sensor angles, and the estimator's
//     crank angle wrapped to one turn (the control law needs no turn count; a fixed estimator
//     keeps its unwrapped state internally);
//   - dt Q0_31 seconds (1 kHz tick).
// - Rate: one sample per control tick (1 kHz).
// - No floating point (included from core_fixed/src).
#pragma once

#include <cstdint>

#include "ebike/fixed/angle.hpp"
#include "ebike/fixed/q.hpp"

namespace ebike::fixed::cvt {

using Q12_19 = Q<12, 19>;
using Q3_28 = Q<3, 28>;

using Torque = Q8_23;
using ShaftSpeed = Q8_23;   // crank and wheel, rad/s
using BikeSpeed = Q8_23;    // m/s
using MotorSpeed = Q12_19;  // MG1, rad/s
using TorqueRate = Q12_19;  // N·m/s
using Gradient = Q2_29;     // rad
using Phase = Q3_28;        // rad
using Duration = Q0_31;     // s

// Same enumerators and values as ebike::cvt::EstimatorMode (core_fixed cannot include the
// float core's headers); the host converter casts between the two.
enum class EstimatorMode : std::uint8_t { kStandstill, kConstantTorque, kSine };

// Mirror of ebike::cvt::Measurement.
struct Measurement {
  BinaryAngle crank_angle{};
  BinaryAngle mg1_angle{};
  MotorSpeed mg1_speed_rad_s{};
  Torque mg1_torque_nm{};
  Torque mg2_torque_nm{};
  bool mg2_valid = false;
  Duration dt_s = Duration::from_raw(2147484);  // 1 ms
};

// Mirror of ebike::cvt::Estimate.
struct Estimate {
  Torque cyclist_torque_nm{};
  Torque cyclist_offset_nm{};
  Torque cyclist_max_nm{};
  Phase cyclist_phase_rad{};
  BinaryAngle crank_angle{};  // wrapped (the float struct holds the unwrapped angle)
  ShaftSpeed crank_speed_rad_s{};
  ShaftSpeed wheel_speed_rad_s{};
  BikeSpeed bike_speed_mps{};
  MotorSpeed mg1_speed_rad_s{};
  Gradient gradient_rad{};
  EstimatorMode mode = EstimatorMode::kStandstill;
  bool valid = false;
  std::uint32_t fault_bits = 0;
};

// Mirror of ebike::cvt::kMg1TorqueNoCapNm: 250 N·m, exact in Q8_23.
inline constexpr Torque kMg1TorqueNoCap = Torque::from_raw(std::int64_t{250} << 23);

// Mirror of ebike::cvt::Command. mg1_torque_limit_nm: MG1's torque cap, Q8_23 (the torque
// format; the caps the limiter sets are <= 12 N·m, LSB 1.2e-7 N·m); <= 0 = MG1 free.
struct Command {
  MotorSpeed mg1_speed_target_rad_s{};
  Torque mg2_torque_target_nm{};
  Torque mg1_torque_limit_nm = kMg1TorqueNoCap;
};

}  // namespace ebike::fixed::cvt
