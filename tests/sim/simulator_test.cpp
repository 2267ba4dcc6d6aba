#include "ebike/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace ebike::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

class SimulatorTest : public ::testing::Test {
 protected:
  static Scenario geared(double mean_nm, double duration_s) {
    Scenario s = ho_30s_30cpm_scenario();
    s.rider.cadence_mode = CadenceMode::Geared;
    s.rider.initial_crank_angle_rad = 1.0;
    s.rider.mean_torque_nm = mean_nm;
    s.duration_s = duration_s;
    return s;
  }
  static void run(Simulator& sim, double command_nm) {
    while (!sim.done()) sim.step(command_nm);
  }
};

TEST_F(SimulatorTest, HoThirtySecondsAtThirtyCpm) {
  // GIVEN Ho's NMT run (30 N·m mean at 30 cpm, 30 s) WHEN simulated without motor THEN the mean true pedal torque is 30 N·m, 15 crank turns, speed rises
  Simulator sim(ho_30s_30cpm_scenario());
  double sum = 0.0;
  int n = 0;
  double half_speed = 0.0;
  while (!sim.done()) {
    sum += sim.truth().pedal_torque_nm;
    ++n;
    sim.step(0.0);
    if (n == 15000) half_speed = sim.truth().speed_mps;
  }
  EXPECT_EQ(n, 30000);
  EXPECT_NEAR(sim.truth().time_s, 30.0, 1e-9);
  EXPECT_NEAR(sum / n, 30.0, 0.01);
  EXPECT_NEAR(sim.truth().cadence_rad_s, kPi, 1e-12);
  EXPECT_GT(sim.truth().speed_mps, half_speed);
  EXPECT_GT(half_speed, 0.0);
  EXPECT_NEAR(sim.truth().rider_energy_j, 30.0 * kPi * 30.0, 0.01 * 30.0 * kPi * 30.0);
}

TEST_F(SimulatorTest, EnergyBookkeepingCloses) {
  // GIVEN a geared rider and a 10 N·m motor WHEN run 20 s THEN crank work ≈ rider work on the bike, motor energy ≈ motor work, battery = motor / η, Σ work = KE
  Simulator sim(geared(25.0, 20.0));
  run(sim, 10.0);
  const Truth t = sim.truth();
  const BikeEnergy& e = t.bike_energy;
  EXPECT_NEAR(t.rider_energy_j, e.rider_work_j, 0.005 * e.rider_work_j);
  EXPECT_NEAR(t.motor_energy_j, e.motor_work_j, 0.005 * e.motor_work_j);
  EXPECT_NEAR(t.battery_energy_j, t.motor_energy_j / sim.scenario().bike.motor.efficiency,
              1e-6 * t.battery_energy_j);
  const double sum = e.rider_work_j + e.motor_work_j - e.rolling_loss_j - e.viscous_loss_j -
                     e.aero_loss_j - e.potential_gain_j - e.brake_loss_j;
  EXPECT_NEAR(sum, t.kinetic_energy_j, 1e-6 * t.kinetic_energy_j);
}

TEST_F(SimulatorTest, HeadwindSlowsTailwindHelps) {
  // GIVEN the same rider WHEN riding 30 s in 4 m/s headwind, still air and 4 m/s tailwind THEN distances order tail > still > head
  double dist[3];
  const double winds[3] = {4.0, 0.0, -4.0};
  for (int i = 0; i < 3; ++i) {
    Scenario s = geared(25.0, 30.0);
    s.headwind_mps.points = {{0.0, winds[i]}};
    Simulator sim(s);
    run(sim, 0.0);
    dist[i] = sim.truth().distance_m;
  }
  EXPECT_LT(dist[0], dist[1]);
  EXPECT_LT(dist[1], dist[2]);
}

TEST_F(SimulatorTest, StopPedallingThenCoast) {
  // GIVEN a rider cruising at 25 km/h WHEN pedalling stops at 20 s THEN torque and cadence are 0 and the bike slows
  Scenario s = ho_30s_30cpm_scenario();
  s.rider.model = RiderModel::HoldSpeed;
  s.rider.cadence_mode = CadenceMode::Geared;
  s.rider.target_speed_mps = 6.944;
  s.initial_speed_mps = 6.944;
  s.events.rider_stop_s = 20.0;
  s.duration_s = 30.0;
  Simulator sim(s);
  while (sim.truth().time_s < 20.0 - 1e-9) sim.step(0.0);
  const double at_stop = sim.truth().speed_mps;
  EXPECT_NEAR(at_stop, 6.944, 0.35);
  run(sim, 0.0);
  EXPECT_EQ(sim.truth().pedal_torque_nm, 0.0);
  EXPECT_EQ(sim.truth().cadence_rad_s, 0.0);
  EXPECT_LT(sim.truth().speed_mps, at_stop - 0.5);
  EXPECT_EQ(sim.sense().cadence_rad_s, 0.0);  // the PAS timed out
}

TEST_F(SimulatorTest, HoldSpeedRiderReachesHosTarget) {
  // GIVEN Ho's experiment rider holding 15.88 rad/s WHEN riding 60 s THEN the wheel turns at 15.88 rad/s ± 2 %
  Scenario s = geared(0.0, 60.0);
  s.rider.model = RiderModel::HoldSpeed;
  Simulator sim(s);
  run(sim, 0.0);
  EXPECT_NEAR(sim.truth().wheel_speed_rad_s, 15.88, 0.02 * 15.88);
  EXPECT_NEAR(sim.sense().wheel_speed_mps, 15.88 * 0.35, 0.03 * 15.88 * 0.35);  // Hall estimate
}

TEST_F(SimulatorTest, BrakeStopsTheBikeWithoutRollingBack) {
  // GIVEN a bike at 5 m/s on the flat WHEN the brake is held from 1 s THEN it stops, stays at 0 and the frame shows the brake
  Scenario s = geared(0.0, 10.0);
  s.initial_speed_mps = 5.0;
  s.events.brake = {{1.0, 9.0}};
  s.events.rider_stop_s = 0.0;
  Simulator sim(s);
  double min_speed = 10.0;
  bool saw_brake = false;
  while (!sim.done()) {
    sim.step(0.0);
    min_speed = std::min(min_speed, sim.truth().speed_mps);
    saw_brake = saw_brake || sim.sense().brake;
  }
  EXPECT_TRUE(saw_brake);
  EXPECT_EQ(sim.truth().speed_mps, 0.0);
  EXPECT_GE(min_speed, 0.0);
  EXPECT_GT(sim.truth().bike_energy.brake_loss_j, 0.0);
}

TEST_F(SimulatorTest, SameSeedSameRun) {
  // GIVEN two simulators with one scenario WHEN stepped with the same commands THEN every frame is identical
  Scenario s = geared(25.0, 3.0);
  Simulator a(s);
  Simulator b(s);
  bool same = true;
  while (!a.done()) {
    a.step(5.0);
    b.step(5.0);
    same = same && a.sense().pedal_torque_nm == b.sense().pedal_torque_nm &&
           a.sense().wheel_speed_mps == b.sense().wheel_speed_mps;
  }
  EXPECT_TRUE(same);
}

TEST_F(SimulatorTest, FrameCarriesEventsAndMapsToTheLawInput) {
  // GIVEN assist and walk events WHEN the simulator passes them THEN the frame and the law input show them
  Scenario s = geared(20.0, 3.0);
  s.events.assist_level = {{0.0, 1}, {1.0, 3}};
  s.events.walk = {{2.0, 2.5}};
  Simulator sim(s);
  EXPECT_EQ(sim.sense().assist_level, 1);
  while (sim.truth().time_s < 2.2) sim.step(0.0);
  const SensorFrame f = sim.sense();
  EXPECT_EQ(f.assist_level, 3);
  EXPECT_TRUE(f.walk);
  const auto in = to_assist_input(f);
  EXPECT_EQ(in.assist_level, 3);
  EXPECT_TRUE(in.walk);
  EXPECT_EQ(in.pedal_torque_nm, f.pedal_torque_nm);
  EXPECT_EQ(in.dt_s, 1e-3);
  EXPECT_GE(f.crank_angle_rad, 0.0);
  EXPECT_LT(f.crank_angle_rad, 2.0 * kPi);
}

TEST_F(SimulatorTest, MeasuredTorqueTracksTruthWithinNoise) {
  // GIVEN Ho's ADC torque sensor WHEN riding 5 s THEN measured and true pedal torque differ by at most a few LSB + noise
  Simulator sim(geared(25.0, 5.0));
  double worst = 0.0;
  while (!sim.done()) {
    sim.step(0.0);
    worst = std::max(worst, std::abs(sim.sense().pedal_torque_nm - sim.truth().pedal_torque_nm));
  }
  EXPECT_LT(worst, 0.6);  // 5σ of 3 mV ≈ 0.46 N·m + ½ LSB
  EXPECT_GT(worst, 0.0);
}

}  // namespace
}  // namespace ebike::sim
