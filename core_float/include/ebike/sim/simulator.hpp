// Simulator: bike + motor + rider + sensors, one fixed tick at a time.
//
// Conventions
// - Per tick: sense() gives what the controller reads now; step(command) applies the motor
//   command for one dt (motor lag, bike dynamics, rider, then the sensors observe the new
//   state). truth() is the true state after the last step.
// - Signs and frames as in bike.hpp / rider.hpp; the torque command is at the hub, N·m.
// - Rate: dt_s from the scenario (1 ms default). Construction allocates (copies the
//   scenario); step() and sense() never allocate and never throw.
// - Battery energy = ∫ motor mechanical power / efficiency (× efficiency when negative).
#pragma once

#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/sim/bike.hpp"
#include "ebike/sim/motor.hpp"
#include "ebike/sim/rider.hpp"
#include "ebike/sim/scenario.hpp"
#include "ebike/sim/sensors.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>

namespace ebike::sim {

struct SensorFrame {
  double time_s = 0.0;
  double dt_s = 1e-3;
  double pedal_torque_nm = 0.0;  // measured, crank axle
  double crank_angle_rad = 0.0;  // from the PAS edges, [0, 2π)
  double cadence_rad_s = 0.0;    // from the PAS period, signed
  double wheel_speed_mps = 0.0;  // from the Hall sectors or the encoder
  bool brake = false;
  bool walk = false;
  std::uint8_t assist_level = 0;
  // Raw readings.
  std::uint32_t torque_adc_counts = 0;
  std::int64_t pas_edge_count = 0;
  int pas_direction = 0;
  int hall_sector = 0;
  std::int64_t encoder_count = 0;
};

struct Truth {
  double time_s = 0.0;
  double distance_m = 0.0;
  double speed_mps = 0.0;
  double wheel_speed_rad_s = 0.0;
  double wheel_accel_rad_s2 = 0.0;
  double pedal_torque_nm = 0.0;
  double crank_angle_rad = 0.0;
  double cadence_rad_s = 0.0;
  double motor_torque_nm = 0.0;   // actual, at the hub
  double motor_command_nm = 0.0;  // last command received
  double rider_energy_j = 0.0;    // ∫ pedal torque × cadence (crank work)
  double motor_energy_j = 0.0;    // ∫ motor torque × wheel speed (mechanical)
  double battery_energy_j = 0.0;
  double kinetic_energy_j = 0.0;
  double slope_rad = 0.0;
  double headwind_mps = 0.0;
  BikeEnergy bike_energy{};
  BikeLoads loads{};
};

// Inline: called once per tick by every closed loop (harness, benchmarks, ebike-sim).
[[nodiscard]] inline law::AssistInput<flt::Numerics> to_assist_input(
    const SensorFrame& f) noexcept {
  law::AssistInput<flt::Numerics> in{};
  in.pedal_torque_nm = f.pedal_torque_nm;
  in.crank_angle = f.crank_angle_rad;
  in.cadence_rad_s = f.cadence_rad_s;
  in.wheel_speed_mps = f.wheel_speed_mps;
  in.dt_s = f.dt_s;
  in.assist_level = std::min(f.assist_level, law::kMaxAssistLevel);
  in.brake = f.brake;
  in.walk = f.walk;
  return in;
}

class Simulator {
 public:
  explicit Simulator(const Scenario& scenario);

  [[nodiscard]] SensorFrame sense() const noexcept { return frame_; }
  void step(double motor_torque_command_nm) noexcept;
  [[nodiscard]] Truth truth() const noexcept;

  [[nodiscard]] bool done() const noexcept { return time_s_ >= end_time_s_; }
  [[nodiscard]] const Scenario& scenario() const noexcept { return scenario_; }

 private:
  [[nodiscard]] RiderContext rider_context() const noexcept;
  void update_events() noexcept;
  void update_time_events() noexcept;
  void observe() noexcept;

  Scenario scenario_;
  double end_time_s_;  // duration − dt/2, as done() compares
  Bike bike_;
  Motor motor_;
  Rider rider_;
  AnalogTorqueSensor torque_sensor_;
  PasSensor pas_;
  HallWheelSensor hall_;
  EncoderWheelSensor encoder_;
  SensorFrame frame_{};
  std::uint64_t steps_ = 0;
  double time_s_ = 0.0;
  double command_nm_ = 0.0;
  double rider_energy_j_ = 0.0;
  double motor_energy_j_ = 0.0;
  double battery_energy_j_ = 0.0;
  double slope_rad_ = 0.0;
  double headwind_mps_ = 0.0;
  bool brake_ = false;
  bool walk_ = false;
  bool pedalling_ = true;
  bool backpedal_ = false;
  std::uint8_t assist_level_ = 0;
  // The event windows, assist changes and the rider's stop are functions of time alone: their
  // state holds over [events_from_s_, events_until_s_), up to the next boundary after the time
  // they were evaluated at, and is re-evaluated only outside it.
  double events_from_s_ = 0.0;
  double events_until_s_ = -std::numeric_limits<double>::infinity();
  // Segment cursors of the road's slope table and the headwind table (when sorted).
  std::size_t slope_cursor_ = 0;
  std::size_t headwind_cursor_ = 0;
  bool slope_sorted_ = true;
  bool headwind_sorted_ = true;
};

}  // namespace ebike::sim
