#include "ebike/cvt/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace ebike::cvt {
namespace {

double finite_or_zero(double v) noexcept { return std::isfinite(v) ? v : 0.0; }

constexpr double kRpm = 2.0 * std::numbers::pi / 60.0;

// MG1 torque that holds a steady rider torque (drivetrain.hpp: T_mg1 = K_ms rho / K_rc T_cyc),
// used to preload the speed loop of the cruise presets so they start without a transient.
double holding_mg1_torque_nm(const DrivetrainParams& p, double cyclist_nm) {
  return p.k_mg1_sun * p.rho / p.k_ring_crank * cyclist_nm;
}

RiderSegment pedal(double start_s, TorqueShape shape, double magnitude_nm, double offset_nm,
                   double phase_rad, double transition_s) {
  RiderSegment s;
  s.start_s = start_s;
  s.action = RiderAction::kPedal;
  s.shape = ShapeParams{shape, magnitude_nm, offset_nm, phase_rad};
  s.transition_s = transition_s;
  return s;
}

RiderSegment action(double start_s, RiderAction a, double transition_s) {
  RiderSegment s;
  s.start_s = start_s;
  s.action = a;
  s.transition_s = transition_s;
  return s;
}

}  // namespace

double gradient_at(const GradientProfile& g, double time_s, double distance_m) noexcept {
  const std::size_t n = std::min(g.count, kMaxGradientPoints);
  if (n == 0) {
    return 0.0;
  }
  const double x = finite_or_zero(g.axis == GradientProfile::Axis::kTime ? time_s : distance_m);
  if (x <= g.points[0].x) {
    return finite_or_zero(g.points[0].gradient_rad);
  }
  for (std::size_t i = 1; i < n; ++i) {
    const auto& a = g.points[i - 1];
    const auto& b = g.points[i];
    if (x < b.x) {
      const double span = b.x - a.x;
      const double f = span > 0.0 ? (x - a.x) / span : 1.0;
      return finite_or_zero(a.gradient_rad + f * (b.gradient_rad - a.gradient_rad));
    }
  }
  return finite_or_zero(g.points[n - 1].gradient_rad);
}

namespace scenarios {

Scenario start_from_standstill() {
  Scenario s;
  s.name = "start_from_standstill";
  s.duration_s = 15.0;  // seed 002 sec. 3.3.5, Fig. 19: a 15 s test
  s.initial.crank_angle_rad = 0.25 * std::numbers::pi;
  s.initial.chain_gap_rad = 0.5 * s.plant.chain_freeplay_rad;
  s.program.then(action(0.0, RiderAction::kCoast, 0.0))
      .then(pedal(0.5, TorqueShape::kDeruyter, 30.0, 5.0, -0.5 * std::numbers::pi, 0.5));
  return s;
}

Scenario stop_pedalling_at_speed() {
  Scenario s;
  s.name = "stop_pedalling_at_speed";
  s.duration_s = 4.0;
  s.initial.speed_mps = 20.0 / 3.6;
  s.initial.crank_rad_s = 70.0 * kRpm;
  s.initial.chain_gap_rad = 0.5 * s.plant.chain_freeplay_rad;
  // At 70 rpm the cadence feedback leaves 53 % of the 3.4 N m mean: about the 1.8 N m that
  // holds 20 km/h on the flat (docs/cvt-model.md, steady state).
  s.program.then(pedal(0.0, TorqueShape::kWilberts, 3.4, 0.0, 0.0, 0.0))
      .then(action(2.0, RiderAction::kCoast, 0.0));
  s.initial.mg1_torque_nm = holding_mg1_torque_nm(s.drivetrain, 3.4 * (1.0 - 70.0 / 150.0));
  return s;
}

Scenario standstill_foot_on_pedal() {
  Scenario s;
  s.name = "standstill_foot_on_pedal";
  s.duration_s = 5.0;
  s.initial.crank_angle_rad = 0.5 * std::numbers::pi;          // forward pedal horizontal
  s.initial.chain_gap_rad = 0.5 * s.plant.chain_freeplay_rad;  // the foot took up the slack
  RiderSegment foot = action(0.0, RiderAction::kStand, 0.0);
  foot.stand_force_n = 120.0;  // a resting foot: 20.4 N m at the 0.17 m crank
  foot.brake_force_n = 400.0;  // 140 N m at the wheel > the 68 N m the foot puts there
  s.program.then(foot);
  return s;
}

Scenario backpedal_at_speed() {
  Scenario s;
  s.name = "backpedal_at_speed";
  s.duration_s = 5.0;
  s.initial.speed_mps = 20.0 / 3.6;
  s.initial.crank_rad_s = 70.0 * kRpm;
  s.initial.chain_gap_rad = 0.5 * s.plant.chain_freeplay_rad;
  RiderSegment back = action(2.0, RiderAction::kBackpedal, 0.2);
  // 15 N m: MG1 reacts 0.227 of it, 3.4 N m, inside the 3.75 N m that 750 W allows at the
  // 200 rad/s MG1 runs at here. 25 N m would step through MG1 (seed 002 sec. 3.3.4).
  back.push_nm = 15.0;
  s.program.then(pedal(0.0, TorqueShape::kWilberts, 3.4, 0.0, 0.0, 0.0)).then(back);
  s.initial.mg1_torque_nm = holding_mg1_torque_nm(s.drivetrain, 3.4 * (1.0 - 70.0 / 150.0));
  return s;
}

Scenario uphill_constant() {
  Scenario s;
  s.name = "uphill_constant";
  s.duration_s = 20.0;
  s.initial.speed_mps = 12.0 / 3.6;
  s.initial.crank_rad_s = 70.0 * kRpm;
  s.initial.chain_gap_rad = 0.5 * s.plant.chain_freeplay_rad;
  s.gradient = GradientProfile::constant(std::atan(0.05));
  // Deruyter mean 0.5 * 14 + 5 = 12 N m, 53 % of it at 70 rpm: about the 6.2 N m that holds
  // 12 km/h on 5 %.
  s.program.then(pedal(0.0, TorqueShape::kDeruyter, 14.0, 5.0, -0.5 * std::numbers::pi, 0.0));
  s.initial.mg1_torque_nm = holding_mg1_torque_nm(s.drivetrain, 12.0 * (1.0 - 70.0 / 150.0));
  return s;
}

}  // namespace scenarios

Simulator::Simulator(const Scenario& scenario) noexcept
    : scenario_(scenario),
      dt_s_((std::isfinite(scenario.dt_s) && scenario.dt_s > 0.0) ? std::fmin(scenario.dt_s, 0.1)
                                                                  : 1.0e-3),
      plant_(scenario.drivetrain, scenario.plant),
      rider_(scenario.rider, scenario.program),
      sensors_(scenario.sensors, scenario.seed) {
  reset();
}

void Simulator::reset() noexcept {
  plant_.reset(scenario_.initial);
  sensors_.reset(scenario_.seed);
  ticks_ = 0;
  time_s_ = 0.0;
  truth_ = Truth{};
  last_input_ = PlantInput{};
  last_rider_ = RiderOutput{};
  last_input_.gradient_rad = gradient_at(scenario_.gradient, 0.0, 0.0);
  fill_truth();
}

SensorTruth Simulator::sensor_truth() const noexcept {
  const PlantState& s = plant_.state();
  SensorTruth t;
  t.crank_angle_rad = s.crank_rad;
  t.mg1_angle_rad = plant_.mg1_angle_rad();
  t.mg1_speed_rad_s = plant_.mg1_speed_rad_s();
  t.mg1_torque_nm = s.mg1_torque_nm;
  t.mg2_torque_nm = s.mg2_torque_nm;
  t.mg2_fitted = plant_.drivetrain().mg2_fitted;
  return t;
}

Measurement Simulator::initial_measurement() noexcept {
  return sensors_.sample(sensor_truth(), dt_s_);
}

void Simulator::fill_truth() noexcept {
  const PlantState& s = plant_.state();
  const DrivetrainParams& p = plant_.drivetrain();
  Truth& t = truth_;
  t.time_s = time_s_;
  t.distance_m = s.distance_m;
  t.gradient_rad = last_input_.gradient_rad;
  t.headwind_mps = last_input_.headwind_mps;
  t.cyclist_torque_nm = last_input_.cyclist_torque_nm;
  t.cyclist_equivalent = last_rider_.equivalent;
  t.brake_force_n = last_input_.brake_force_n;
  t.crank_angle_rad = s.crank_rad;
  t.crank_speed_rad_s = s.crank_rad_s;
  t.sun_angle_rad = s.sun_rad;
  t.carrier_angle_rad = s.carrier_rad;
  t.sun_speed_rad_s = s.sun_rad_s;
  t.wheel_speed_rad_s = s.carrier_rad_s;
  t.bike_speed_mps = plant_.bike_speed_mps();
  t.mg1_angle_rad = plant_.mg1_angle_rad();
  t.mg1_speed_rad_s = plant_.mg1_speed_rad_s();
  t.mg1_torque_nm = s.mg1_torque_nm;
  t.mg2_torque_nm = s.mg2_torque_nm;
  t.mg1_speed_target_rad_s = last_input_.mg1_speed_target_rad_s;
  t.mg2_torque_target_nm = p.mg2_fitted ? last_input_.mg2_torque_target_nm : 0.0;
  t.mg1_torque_limit_nm = last_input_.mg1_torque_limit_nm;
  t.load_torque_nm = load_torque_nm(p, t.bike_speed_mps, t.gradient_rad);
  t.chain_gap_rad = plant_.chain_gap_rad();
  t.chain_side = s.chain_side;
  t.rider_work_j = s.rider_work_j;
  t.mg1_work_j = s.mg1_work_j;
  t.mg2_work_j = s.mg2_work_j;
  t.rider_segment = last_rider_.segment;
}

SimStep Simulator::step(const Command& command) noexcept {
  const PlantState& s = plant_.state();
  last_rider_ = rider_.evaluate(time_s_, s.crank_rad, s.crank_rad_s);
  PlantInput in;
  in.cyclist_torque_nm = last_rider_.torque_nm;
  in.brake_force_n = last_rider_.brake_force_n;
  in.mg1_speed_target_rad_s = command.mg1_speed_target_rad_s;
  in.mg2_torque_target_nm = command.mg2_torque_target_nm;
  in.mg1_torque_limit_nm = command.mg1_torque_limit_nm;
  in.gradient_rad = gradient_at(scenario_.gradient, time_s_, s.distance_m);
  in.headwind_mps = scenario_.headwind_mps;
  last_input_ = sanitised(plant_.params(), in);
  plant_.step(last_input_, dt_s_);
  ++ticks_;
  time_s_ = static_cast<double>(ticks_) * dt_s_;
  fill_truth();
  SimStep out;
  out.measurement = sensors_.sample(sensor_truth(), dt_s_);
  out.truth = truth_;
  return out;
}

}  // namespace ebike::cvt
