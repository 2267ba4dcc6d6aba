#include "ebike/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

// The helpers of step() are also called once by the constructor; without the attribute GCC
// keeps them out of line (two callers), and a call per helper per tick spills every live
// double (all XMM registers are caller-saved).
#define EBIKE_SIM_TICK_INLINE [[gnu::always_inline]] inline

namespace ebike::sim {

namespace {

AnalogTorqueSensorParams torque_params(const SensorChoice& c) noexcept {
  AnalogTorqueSensorParams p =
      c.torque == TorqueSensorKind::Gmm ? fan_gmm_sensor() : ho_torque_sensor();
  p.noise_std_v = c.torque_noise_v;
  return p;
}

bool any_contains(const std::vector<TimeWindow>& windows, double t_s) noexcept {
  return std::any_of(windows.begin(), windows.end(),
                     [t_s](const TimeWindow& w) { return w.contains(t_s); });
}

// The earliest boundary after t_s at which a window's contains() can change.
void next_boundary(const std::vector<TimeWindow>& windows, double t_s, double& next_s) noexcept {
  for (const TimeWindow& w : windows) {
    if (w.on_s > t_s) next_s = std::min(next_s, w.on_s);
    if (w.off_s > t_s) next_s = std::min(next_s, w.off_s);
  }
}

}  // namespace

// to_assist_input() is inline in simulator.hpp.

Simulator::Simulator(const Scenario& scenario)
    : scenario_(scenario),
      end_time_s_(scenario.duration_s - 0.5 * scenario.dt_s),
      bike_(scenario.bike, scenario.initial_speed_mps),
      motor_(scenario.bike.motor, scenario.dt_s),
      rider_(scenario.rider),
      torque_sensor_(torque_params(scenario.sensors), scenario.seed),
      pas_(scenario.sensors.pas_pulses_per_rev, scenario.sensors.pas_timeout_s,
           scenario.rider.initial_crank_angle_rad, 0.0),
      hall_(scenario.sensors.hall_pole_pairs, scenario.bike.wheel_radius_m,
            scenario.sensors.hall_timeout_s, 0.0, 0.0),
      encoder_(scenario.sensors.encoder_ppr, scenario.bike.wheel_radius_m,
               scenario.sensors.butterworth_cutoff_hz, scenario.dt_s, 0.0,
               scenario.initial_speed_mps / scenario.bike.wheel_radius_m),
      slope_sorted_(scenario.road.slope_rad.is_sorted()),
      headwind_sorted_(scenario.headwind_mps.is_sorted()) {
  update_events();
  rider_.update(rider_context(), scenario_.dt_s);
  observe();
}

EBIKE_SIM_TICK_INLINE RiderContext Simulator::rider_context() const noexcept {
  RiderContext ctx;
  ctx.time_s = time_s_;
  ctx.speed_mps = bike_.speed_mps();
  // Read by the rider in the geared cadence mode only: no division per tick otherwise.
  if (scenario_.rider.cadence_mode == CadenceMode::Geared)
    ctx.pedal_wheel_speed_rad_s = bike_.pedal_wheel_speed_rad_s();
  ctx.crank_to_wheel_torque_ratio = scenario_.bike.crank_to_wheel_torque_ratio;
  ctx.slope_rad = slope_rad_;
  ctx.pedalling = pedalling_;
  ctx.backpedal = backpedal_;
  return ctx;
}

void Simulator::update_time_events() noexcept {
  const Events& ev = scenario_.events;
  brake_ = any_contains(ev.brake, time_s_);
  walk_ = any_contains(ev.walk, time_s_);
  backpedal_ = any_contains(ev.backpedal, time_s_);
  pedalling_ = time_s_ < ev.rider_stop_s && !any_contains(ev.rider_pause, time_s_);
  std::uint8_t level = 0;
  for (const AssistChange& c : ev.assist_level) {
    if (c.time_s <= time_s_) level = c.level;
  }
  assist_level_ = level;
  // Every predicate above changes only where time_s_ reaches a boundary (t >= on, t < off,
  // c.time_s <= t, t < rider_stop_s), so they hold until the first boundary after now.
  double next_s = std::numeric_limits<double>::infinity();
  next_boundary(ev.brake, time_s_, next_s);
  next_boundary(ev.walk, time_s_, next_s);
  next_boundary(ev.backpedal, time_s_, next_s);
  next_boundary(ev.rider_pause, time_s_, next_s);
  for (const AssistChange& c : ev.assist_level) {
    if (c.time_s > time_s_) next_s = std::min(next_s, c.time_s);
  }
  if (ev.rider_stop_s > time_s_) next_s = std::min(next_s, ev.rider_stop_s);
  events_from_s_ = time_s_;
  events_until_s_ = next_s;
}

EBIKE_SIM_TICK_INLINE void Simulator::update_events() noexcept {
  const double x = scenario_.road.axis == RoadAxis::Distance ? bike_.distance_m() : time_s_;
  slope_rad_ = slope_sorted_ ? scenario_.road.slope_rad.at(x, slope_cursor_)
                             : scenario_.road.slope_rad.at(x);
  headwind_mps_ = headwind_sorted_ ? scenario_.headwind_mps.at(time_s_, headwind_cursor_)
                                   : scenario_.headwind_mps.at(time_s_);
  if (!(time_s_ >= events_from_s_ && time_s_ < events_until_s_)) update_time_events();
}

EBIKE_SIM_TICK_INLINE void Simulator::observe() noexcept {
  const SensorChoice& c = scenario_.sensors;
  frame_.time_s = time_s_;
  frame_.dt_s = scenario_.dt_s;
  if (c.torque == TorqueSensorKind::Ideal) {
    frame_.pedal_torque_nm = rider_.torque_nm();
  } else {
    frame_.pedal_torque_nm = torque_sensor_.measure(rider_.torque_nm());
    frame_.torque_adc_counts = torque_sensor_.last_counts();
  }
  pas_.update(rider_.crank_angle_unwrapped_rad(), time_s_);
  frame_.crank_angle_rad = pas_.angle_rad();
  frame_.cadence_rad_s = pas_.cadence_rad_s();
  frame_.pas_edge_count = pas_.edge_count();
  frame_.pas_direction = pas_.direction();
  switch (c.wheel_speed) {
    case WheelSpeedSensorKind::Ideal:
      frame_.wheel_speed_mps = bike_.speed_mps();
      break;
    case WheelSpeedSensorKind::Hall:
      hall_.update(bike_.wheel_angle_rad(), time_s_);
      frame_.wheel_speed_mps = hall_.wheel_speed_mps();
      frame_.hall_sector = hall_.sector();
      break;
    case WheelSpeedSensorKind::Encoder:
      encoder_.update(bike_.wheel_angle_rad());
      frame_.wheel_speed_mps = encoder_.wheel_speed_mps();
      frame_.encoder_count = encoder_.count();
      break;
  }
  frame_.brake = brake_;
  frame_.walk = walk_;
  frame_.assist_level = assist_level_;
}

// The per-tick path: every call below is inline (bike.hpp, motor.hpp, rider.hpp, sensors.hpp,
// scenario.hpp), so one tick is one function.
void Simulator::step(double motor_torque_command_nm) noexcept {
  const double dt = scenario_.dt_s;
  const BikeParams& bp = scenario_.bike;
  command_nm_ = motor_torque_command_nm;

  motor_.step(motor_torque_command_nm, bike_.wheel_speed_rad_s());
  BikeInputs in;
  in.rider_force_n = rider_.torque_nm() * bp.crank_to_wheel_torque_ratio / bp.pedal_wheel_radius_m;
  in.motor_force_n = motor_.torque_nm() / bp.wheel_radius_m;
  in.brake_force_n = brake_ ? bp.max_brake_force_n : 0.0;
  in.slope_rad = slope_rad_;
  in.headwind_mps = headwind_mps_;

  rider_energy_j_ += rider_.torque_nm() * rider_.cadence_rad_s() * dt;
  motor_energy_j_ += motor_.mechanical_power_w() * dt;
  battery_energy_j_ += motor_.battery_power_w() * dt;

  bike_.step(in, dt);
  ++steps_;
  time_s_ = static_cast<double>(steps_) * dt;  // no drift from summing dt

  update_events();
  rider_.advance(rider_context(), dt);
  observe();
}

Truth Simulator::truth() const noexcept {
  Truth t;
  t.time_s = time_s_;
  t.distance_m = bike_.distance_m();
  t.speed_mps = bike_.speed_mps();
  t.wheel_speed_rad_s = bike_.wheel_speed_rad_s();
  t.wheel_accel_rad_s2 = bike_.wheel_accel_rad_s2();
  t.pedal_torque_nm = rider_.torque_nm();
  t.crank_angle_rad = rider_.crank_angle_rad();
  t.cadence_rad_s = rider_.cadence_rad_s();
  t.motor_torque_nm = motor_.torque_nm();
  t.motor_command_nm = command_nm_;
  t.rider_energy_j = rider_energy_j_;
  t.motor_energy_j = motor_energy_j_;
  t.battery_energy_j = battery_energy_j_;
  t.kinetic_energy_j = bike_.kinetic_energy_j();
  t.slope_rad = slope_rad_;
  t.headwind_mps = headwind_mps_;
  t.bike_energy = bike_.energy();
  t.loads = bike_.loads();
  return t;
}

}  // namespace ebike::sim
