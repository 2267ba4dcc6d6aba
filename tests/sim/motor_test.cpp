#include "ebike/sim/motor.hpp"
#include "ebike/sim/bike.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace ebike::sim {
namespace {

class MotorTest : public ::testing::Test {};

TEST_F(MotorTest, FirstOrderLagReaches63PercentAfterOneTimeConstant) {
  // GIVEN Ho's lag with W_b = 125 rad/s WHEN a 20 N·m step is held for 1/W_b THEN the torque is 63.2 % of it
  MotorParams p;
  p.bandwidth_rad_s = 125.0;
  Motor m(p, 1e-4);
  const int n = static_cast<int>(std::lround(1.0 / 125.0 / 1e-4));
  for (int i = 0; i < n; ++i) m.step(20.0, 0.0);
  EXPECT_NEAR(m.torque_nm(), 20.0 * (1.0 - std::exp(-1.0)), 0.01);
}

TEST_F(MotorTest, CommandIsClampedToTheRatedTorqueAndNoRegen) {
  // GIVEN Ho's 45 N·m motor WHEN asked for 100 N·m, then for −20 N·m THEN it settles at 45, then at 0
  Motor m(MotorParams{}, 1e-3);
  for (int i = 0; i < 1000; ++i) m.step(100.0, 5.0);
  EXPECT_NEAR(m.torque_nm(), 45.0, 1e-6);
  for (int i = 0; i < 1000; ++i) m.step(-20.0, 5.0);
  EXPECT_NEAR(m.torque_nm(), 0.0, 1e-6);
}

TEST_F(MotorTest, BatteryPowerIsMechanicalOverEfficiency) {
  // GIVEN a motor at 20 N·m and 10 rad/s WHEN battery power is asked THEN it is 200 W / efficiency
  MotorParams p;
  p.bandwidth_rad_s = 1e5;
  Motor m(p, 1e-3);
  m.step(20.0, 10.0);
  EXPECT_NEAR(m.mechanical_power_w(), 200.0, 1e-6);
  EXPECT_NEAR(m.battery_power_w(), 200.0 / p.efficiency, 1e-6);
}

TEST_F(MotorTest, FanDriveSaturatesItsInputAt5V) {
  // GIVEN Fan's voltage drive at standstill WHEN commanded 10, 1000 and −5 N·m THEN U = 10/6.45 V, 5 V and 0 V
  const BikeParams b = fan_giant_suede_e();
  Motor m(b.motor, 1e-3);
  m.step(10.0, 0.0);
  EXPECT_NEAR(m.input_voltage_v(), 10.0 / (10.0 * 0.258 / 0.4), 1e-9);
  EXPECT_NEAR(m.torque_nm(), 10.0, 1e-9);
  m.step(1000.0, 0.0);
  EXPECT_EQ(m.input_voltage_v(), 5.0);
  m.step(-5.0, 0.0);
  EXPECT_EQ(m.input_voltage_v(), 0.0);
  EXPECT_EQ(m.torque_nm(), 0.0);
}

TEST_F(MotorTest, FanNominalHillVoltageHoldsTheBike) {
  // GIVEN the Giant at standstill WHEN the drive gets 2.79 V THEN its thrust minus back-EMF drag balances |d| of the 3° hill within 2 %
  const BikeParams b = fan_giant_suede_e();
  Motor m(b.motor, 1e-3);
  const double n = fan_thrust_per_volt_n_v(b.motor, b.wheel_radius_m);
  m.step(2.79 * n * b.wheel_radius_m, 0.0);
  EXPECT_NEAR(m.torque_nm() / b.wheel_radius_m, 51.47, 0.02 * 51.47);
}

TEST_F(MotorTest, FanWheelSpeedSaturatesNear23RadPerSecond) {
  // GIVEN the Giant's front wheel on a stand (Fig. 2.14: no road loads) WHEN the drive is held at 3 V and 5 V THEN the wheel settles just under 23 rad/s
  for (double volts : {3.0, 5.0}) {
    BikeParams b = fan_giant_suede_e();
    b.drag_coeff = 0.0;
    b.static_rolling_coeff = 0.0;
    b.dynamic_rolling_n_s_m = 0.0;
    Bike bike(b);
    Motor m(b.motor, 1e-3);
    const double nm_per_v = 10.0 * 0.258 / 0.4;
    for (int i = 0; i < 120000; ++i) {
      m.step(volts * nm_per_v, bike.wheel_speed_rad_s());
      BikeInputs in;
      in.motor_force_n = m.torque_nm() / b.wheel_radius_m;
      bike.step(in, 1e-3);
    }
    EXPECT_GT(bike.wheel_speed_rad_s(), 22.0) << volts;
    EXPECT_LT(bike.wheel_speed_rad_s(), 23.0) << volts;
  }
}

}  // namespace
}  // namespace ebike::sim
