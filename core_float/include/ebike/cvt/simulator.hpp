// The CVT e-bike simulator: rider + plant + sensors stepped together, one control tick at a
// time, from a cvt::Command (the control law's output).
//
// Conventions
// - Per tick: the rider acts on the state at the start of the tick, the plant integrates one
//   dt_s with the command held, the sensors sample the state at the end of the tick. step()
//   returns that Measurement (what the estimator gets next) and the Truth at the end.
// - Signs, frames and units as in drivetrain.hpp; angles in Truth are absolute (unwrapped).
// - Gradient profile: piecewise linear in time or distance, held over a tick.
// - Rate: scenario.dt_s (1 ms). Construction copies the scenario (no heap: every table is a
//   fixed-size array); step() never allocates, never throws, and sanitises the command, so
//   no NaN or unbounded value comes out whatever comes in.
#pragma once

#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/plant.hpp"
#include "ebike/cvt/rider.hpp"
#include "ebike/cvt/sensors.hpp"
#include "ebike/cvt/signals.hpp"

#include <array>
#include <cstddef>
#include <cstdint>

namespace ebike::cvt {

inline constexpr std::size_t kMaxGradientPoints = 8;

// Gradient in rad (positive uphill) as a piecewise-linear function of time or distance,
// constant beyond the first and last point; empty = flat.
struct GradientProfile {
  enum class Axis : std::uint8_t { kTime, kDistance };
  struct Point {
    double x = 0.0;  // s or m
    double gradient_rad = 0.0;
  };
  Axis axis = Axis::kTime;
  std::array<Point, kMaxGradientPoints> points{};
  std::size_t count = 0;

  constexpr GradientProfile& then(double x, double gradient_rad) noexcept {
    if (count < kMaxGradientPoints) {
      points[count++] = Point{x, gradient_rad};
    }
    return *this;
  }
  static constexpr GradientProfile constant(double gradient_rad) noexcept {
    GradientProfile g;
    g.then(0.0, gradient_rad);
    return g;
  }
};

double gradient_at(const GradientProfile& g, double time_s, double distance_m) noexcept;

struct Scenario {
  const char* name = "custom";
  double duration_s = 10.0;
  double dt_s = 1.0e-3;
  DrivetrainParams drivetrain;
  PlantParams plant;
  SensorParams sensors;
  RiderParams rider;
  RiderProgram program;
  GradientProfile gradient;
  double headwind_mps = 0.0;
  PlantInitial initial;
  std::uint64_t seed = 1;
};

// Named presets (seed 002 sec. 3.3.5 / 6.1 and the acceptance of issue 5). Each is a
// complete scenario; a control law supplies the Commands.
namespace scenarios {
// Rest, then pedal (Deruyter shape, 35 N m peak) for 15 s: ride up to speed.
Scenario start_from_standstill();
// Cruise at 20 km/h, 70 rpm, then stop pedalling suddenly at t = 2 s.
Scenario stop_pedalling_at_speed();
// At rest, brake held, a foot resting on the forward pedal (about 20 N m at the crank).
Scenario standstill_foot_on_pedal();
// Cruise at 20 km/h, then push backwards on the pedals (-15 N m) from t = 2 s.
Scenario backpedal_at_speed();
// 5 % (2.86 deg) climb from 12 km/h, steady pedalling.
Scenario uphill_constant();
}  // namespace scenarios

struct Truth {
  double time_s = 0.0;
  double distance_m = 0.0;
  double gradient_rad = 0.0;
  double headwind_mps = 0.0;
  double cyclist_torque_nm = 0.0;         // what the rider applied over the last tick
  DeruyterEquivalent cyclist_equivalent;  // the rider's waveform in the estimator's terms
  double brake_force_n = 0.0;
  double crank_angle_rad = 0.0;  // absolute
  double crank_speed_rad_s = 0.0;
  double sun_angle_rad = 0.0;
  double carrier_angle_rad = 0.0;
  double sun_speed_rad_s = 0.0;
  double wheel_speed_rad_s = 0.0;  // = carrier
  double bike_speed_mps = 0.0;
  double mg1_angle_rad = 0.0;  // absolute
  double mg1_speed_rad_s = 0.0;
  double mg1_torque_nm = 0.0;
  double mg2_torque_nm = 0.0;
  double mg1_speed_target_rad_s = 0.0;  // command after sanitising and the speed limit
  double mg2_torque_target_nm = 0.0;
  double mg1_torque_limit_nm = 0.0;  // the command's MG1 torque cap after sanitising
  double load_torque_nm = 0.0;       // smooth road load at the wheel (load_torque_nm())
  double chain_gap_rad = 0.0;
  int chain_side = 0;
  double rider_work_j = 0.0;
  double mg1_work_j = 0.0;
  double mg2_work_j = 0.0;
  std::size_t rider_segment = 0;
};

struct SimStep {
  Measurement measurement;
  Truth truth;
};

class Simulator {
 public:
  explicit Simulator(const Scenario& scenario) noexcept;

  // Back to t = 0 with the scenario's initial state and seed.
  void reset() noexcept;
  // The measurement of the initial state (before the first step), for the estimator's start.
  Measurement initial_measurement() noexcept;
  // One tick.
  SimStep step(const Command& command) noexcept;

  double time_s() const noexcept { return time_s_; }
  bool finished() const noexcept { return time_s_ >= scenario_.duration_s - 0.5 * dt_s_; }
  const Scenario& scenario() const noexcept { return scenario_; }
  const Plant& plant() const noexcept { return plant_; }
  const Truth& truth() const noexcept { return truth_; }

 private:
  SensorTruth sensor_truth() const noexcept;
  void fill_truth() noexcept;

  Scenario scenario_;
  double dt_s_;
  Plant plant_;
  Rider rider_;
  Sensors sensors_;
  std::uint64_t ticks_ = 0;
  double time_s_ = 0.0;
  Truth truth_;
  PlantInput last_input_;
  RiderOutput last_rider_;
};

}  // namespace ebike::cvt
