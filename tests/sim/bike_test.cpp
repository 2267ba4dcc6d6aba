#include "ebike/sim/bike.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace ebike::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

class BikeTest : public ::testing::Test {
 protected:
  static void run(Bike& bike, const BikeInputs& in, double seconds, double dt = 1e-3) {
    const int n = static_cast<int>(std::lround(seconds / dt));
    for (int i = 0; i < n; ++i) bike.step(in, dt);
  }
};

TEST_F(BikeTest, FanHillCheckFigures) {
  // GIVEN Fan's 65 kg rider on the 30 kg Giant Suede-E WHEN the slope is 3° THEN d = −51.47 N, N_n = 18.43, U = 2.79 V
  const BikeParams p = fan_giant_suede_e();
  const double d = fan_disturbance_n(p, 3.0 * kDeg);
  EXPECT_NEAR(d, -51.47, 0.005);
  const double n = fan_thrust_per_volt_n_v(p.motor, p.wheel_radius_m);
  EXPECT_NEAR(n, 18.43, 0.005);
  EXPECT_NEAR(std::abs(d) / n, 2.79, 0.005);
}

TEST_F(BikeTest, HoRollingCoefficientEq5) {
  // GIVEN Ho's 32 psi tyre WHEN K_roll is evaluated at 0 and 7 m/s THEN it matches eq (5) term by term
  EXPECT_NEAR(ho_rolling_coefficient(32.0, 0.0), 0.0085 + 0.261 / 32.0, 1e-12);
  EXPECT_NEAR(ho_rolling_coefficient(32.0, 7.0), 0.0085 + 0.261 / 32.0 + 2.306e-5 * 49.0 / 32.0,
              1e-12);
  const BikeParams p = ho_bike(70.0);
  EXPECT_NEAR(rolling_force_n(p, 0.0, 0.0), 95.0 * 9.81 * (0.0085 + 0.261 / 32.0), 1e-9);
}

TEST_F(BikeTest, HoWheelInertiaEq10MatchesTable2) {
  // GIVEN Ho's bike with a 70 or 50 kg rider WHEN eq (10) is evaluated THEN J_w is Table 2's 5.8 / 4.6 kg·m²
  EXPECT_NEAR(ho_wheel_inertia_kg_m2(ho_bike(70.0)), 5.8, 0.05);
  EXPECT_NEAR(ho_wheel_inertia_kg_m2(ho_bike(50.0)), 4.6, 0.05);
}

TEST_F(BikeTest, ChenTireEq8InSi) {
  // GIVEN the EL-168 (W = 80 kgf) WHEN eq (8) is evaluated in SI THEN f = 0.012 + W/(2 w_r r_e P_r)
  const BikeParams p = chen_el168();
  const double w = 80.0 * 9.8;
  EXPECT_NEAR(chen_tire_coefficient(p), 0.012 + w / (2.0 * 0.044 * 0.1524 * 60.0 * 6894.757),
              1e-12);
}

TEST_F(BikeTest, AeroSignFollowsRelativeAirSpeed) {
  // GIVEN a bike at 5 m/s WHEN the wind is head, none, tail, or a tailwind faster than the bike THEN drag orders and signs follow v + v_headwind
  const BikeParams p = ho_bike(70.0);
  const double k = 0.5 * 1.2258 * 0.4 * 0.645;
  EXPECT_NEAR(aero_force_n(p, 5.0, 0.0), k * 25.0, 1e-12);
  EXPECT_NEAR(aero_force_n(p, 5.0, 3.0), k * 64.0, 1e-12);
  EXPECT_NEAR(aero_force_n(p, 5.0, -3.0), k * 4.0, 1e-12);
  EXPECT_LT(aero_force_n(p, 5.0, -8.0), 0.0);  // pushed by the tailwind
  EXPECT_GT(aero_force_n(p, 0.0, 2.78), 0.0);  // headwind on a stopped bike resists
}

TEST_F(BikeTest, RollingResistanceNeverPushesAStoppedBike) {
  // GIVEN a stopped bike on the flat WHEN no force, or a drive force below rolling resistance, acts THEN it stays exactly at 0
  Bike bike(ho_bike(70.0));
  run(bike, BikeInputs{}, 2.0);
  EXPECT_EQ(bike.speed_mps(), 0.0);
  BikeInputs weak;
  weak.motor_force_n = 10.0;  // < 15.5 N rolling
  run(bike, weak, 2.0);
  EXPECT_EQ(bike.speed_mps(), 0.0);
  EXPECT_EQ(bike.distance_m(), 0.0);
}

TEST_F(BikeTest, CoastingBikeStopsAtZeroNotBelow) {
  // GIVEN a bike coasting at 3 m/s on the flat WHEN nothing drives it THEN it stops and never goes backwards
  Bike bike(ho_bike(70.0), 3.0);
  double min_speed = 1.0;
  for (int i = 0; i < 60000; ++i) {
    bike.step(BikeInputs{}, 1e-3);
    min_speed = std::min(min_speed, bike.speed_mps());
  }
  EXPECT_EQ(bike.speed_mps(), 0.0);
  EXPECT_GE(min_speed, 0.0);
}

TEST_F(BikeTest, BikeRollsBackDownASteepHillByGravity) {
  // GIVEN a stopped bike on a 3° hill WHEN nothing holds it THEN gravity (not rolling resistance) rolls it back
  Bike bike(ho_bike(70.0));
  BikeInputs in;
  in.slope_rad = 3.0 * kDeg;
  run(bike, in, 1.0);
  EXPECT_LT(bike.speed_mps(), -0.1);
}

TEST_F(BikeTest, SteadyStateSpeedWhereDriveEqualsLoad) {
  // GIVEN a constant 40 N drive on the flat WHEN the bike runs for 300 s THEN its speed is where drive = rolling + aero
  const BikeParams p = ho_bike(70.0);
  const double drive = 40.0;
  double lo = 0.0;
  double hi = 30.0;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (rolling_force_n(p, mid, 0.0) + aero_force_n(p, mid, 0.0) < drive ? lo : hi) = mid;
  }
  Bike bike(p);
  BikeInputs in;
  in.motor_force_n = drive;
  run(bike, in, 300.0);
  EXPECT_NEAR(bike.speed_mps(), lo, 1e-3);
  EXPECT_NEAR(bike.accel_mps2(), 0.0, 1e-4);
}

TEST_F(BikeTest, WorkOfAllForcesEqualsKineticEnergy) {
  // GIVEN rider and motor forces, a slope and a headwind WHEN the bike accelerates for 20 s THEN Σ work = ΔKE
  BikeParams p = fan_giant_suede_e();
  Bike bike(p, 1.0);
  const double ke0 = bike.kinetic_energy_j();
  BikeInputs in;
  in.rider_force_n = 60.0;
  in.motor_force_n = 40.0;
  in.slope_rad = 1.0 * kDeg;
  in.headwind_mps = 2.0;
  run(bike, in, 20.0);
  const BikeEnergy& e = bike.energy();
  const double sum = e.rider_work_j + e.motor_work_j - e.rolling_loss_j - e.viscous_loss_j -
                     e.aero_loss_j - e.potential_gain_j - e.brake_loss_j;
  EXPECT_GT(bike.kinetic_energy_j() - ke0, 100.0);
  EXPECT_NEAR(sum, bike.kinetic_energy_j() - ke0, 1e-6 * bike.kinetic_energy_j());
  EXPECT_NEAR(e.potential_gain_j,
              p.total_mass_kg() * 9.81 * std::sin(1.0 * kDeg) * bike.distance_m(), 1e-6);
}

TEST_F(BikeTest, PresetsByName) {
  // GIVEN the four preset names and a wrong one WHEN looked up THEN the right bikes come back and the wrong one is nullopt
  ASSERT_TRUE(bike_preset("ho_70kg"));
  EXPECT_EQ(bike_preset("ho_50kg")->rider_mass_kg, 50.0);
  EXPECT_EQ(bike_preset("fan_giant_suede_e")->motor.kind, MotorKind::FanVoltageDrive);
  EXPECT_NEAR(bike_preset("chen_el168")->motor.max_torque_nm, 6.858, 1e-3);
  EXPECT_FALSE(bike_preset("ho_80kg"));
}

}  // namespace
}  // namespace ebike::sim
