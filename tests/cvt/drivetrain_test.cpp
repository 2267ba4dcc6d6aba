// ebike/cvt/drivetrain.hpp: the prototype's gear check (seed 002 sec. 4.1), Willis, the
// Lagrange mass matrix against the kinetic energy of the physical bodies, the generalised
// forces against the power of the physical torques, the static equilibrium and the load.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "ebike/cvt/drivetrain.hpp"

namespace ebike::cvt {
namespace {

constexpr double kRpm = 2.0 * std::numbers::pi / 60.0;

class DrivetrainTest : public ::testing::Test {
 protected:
  DrivetrainParams p_;
  // A few (w_sun, w_carrier) pairs covering both signs and the fixed-gear point.
  static constexpr double kSpeeds[][2] = {{0.0, 0.0},    {12.0, 3.0}, {-40.0, 15.0},
                                          {150.0, -2.0}, {0.0, 20.0}, {-7.5, -7.5}};
};

// GIVEN the prototype's gears WHEN MG1 runs at -200 / 0 / +200 rpm with 70 rpm cadence THEN the crank-to-wheel ratio is the seed's 0.105 / 0.301 / 0.497
TEST_F(DrivetrainTest, CrankToWheelRatioMatchesPrototype) {
  // The seed prints three decimals truncated (0.1056 appears as 0.105), so |error| < 1e-3.
  const double crank = 70.0 * kRpm;
  EXPECT_NEAR(crank_to_wheel_ratio(p_, -200.0 * kRpm, crank), 0.105, 1e-3);
  EXPECT_NEAR(crank_to_wheel_ratio(p_, 0.0, crank), 0.301, 1e-3);
  EXPECT_NEAR(crank_to_wheel_ratio(p_, 200.0 * kRpm, crank), 0.497, 1e-3);
  // At MG1 = 0 the ratio is K_rc / (1 + rho) exactly (sun held: fixed gear).
  EXPECT_DOUBLE_EQ(crank_to_wheel_ratio(p_, 0.0, crank), p_.k_ring_crank / (1.0 + p_.rho));
}

// GIVEN any sun and carrier speeds WHEN the ring speed is derived THEN the Willis equation w_r + rho w_s - (1+rho) w_c = 0 holds and the crank and MG1 follow their reductions
TEST_F(DrivetrainTest, DerivedSpeedsSatisfyWillis) {
  for (const auto& w : kSpeeds) {
    const double ring = ring_speed(p_, w[0], w[1]);
    EXPECT_NEAR(ring + p_.rho * w[0] - (1.0 + p_.rho) * w[1], 0.0, 1e-12);
    EXPECT_NEAR(crank_speed(p_, w[0], w[1]) * p_.k_ring_crank, ring, 1e-12);
    EXPECT_NEAR(mg1_speed(p_, w[0]) * p_.k_mg1_sun, w[0], 1e-12);
  }
}

// GIVEN any generalised speeds WHEN the Lagrangian kinetic energy 1/2 q'^T M q' is evaluated THEN it equals the sum of the bodies' energies at their own shafts
TEST_F(DrivetrainTest, MassMatrixReproducesBodyKineticEnergy) {
  for (const auto& w : kSpeeds) {
    const double w_mg1 = w[0] / p_.k_mg1_sun;
    const double w_ring = (1.0 + p_.rho) * w[1] - p_.rho * w[0];
    const double w_crank = w_ring / p_.k_ring_crank;
    const double v = w[1] * p_.wheel_radius_m;
    const double bodies = 0.5 * p_.j_mg1_kgm2 * w_mg1 * w_mg1 +
                          0.5 * p_.j_crank_kgm2 * w_crank * w_crank +
                          0.5 * p_.j_wheels_kgm2 * w[1] * w[1] + 0.5 * p_.mass_kg * v * v;
    EXPECT_NEAR(kinetic_energy_j(p_, w[0], w[1]), bodies, 1e-12 * (1.0 + bodies));
  }
  const MassMatrix m = mass_matrix(p_);
  EXPECT_GT(m.m11, 0.0);
  EXPECT_GT(m.m11 * m.m22 - m.m12 * m.m12, 0.0);  // positive definite
}

// GIVEN torques on every shaft WHEN the generalised forces are formed THEN their power Q . q' equals the physical power of the torques (virtual work)
TEST_F(DrivetrainTest, GeneralisedForcesMatchPhysicalPower) {
  const DriveTorques t{3.0, 25.0, -8.0, 11.0};
  for (const auto& w : kSpeeds) {
    const auto q = generalised_forces(p_, t);
    const double physical = t.mg1_nm * mg1_speed(p_, w[0]) +
                            t.cyclist_nm * crank_speed(p_, w[0], w[1]) +
                            (t.mg2_nm - t.load_nm) * w[1];
    EXPECT_NEAR(q[0] * w[0] + q[1] * w[1], physical, 1e-10);
  }
}

// GIVEN a rider torque WHEN MG1 applies K_ms rho / K_rc times it THEN the sun's generalised force vanishes and the wheel gets (1+rho)/K_rc times the rider torque (ideal-gear torque relations)
TEST_F(DrivetrainTest, StaticEquilibriumOfMg1) {
  const double t_cyc = 40.0;
  const double t_mg1 = p_.k_mg1_sun * p_.rho / p_.k_ring_crank * t_cyc;
  const auto q = generalised_forces(p_, DriveTorques{t_mg1, t_cyc, 0.0, 0.0});
  EXPECT_NEAR(q[0], 0.0, 1e-12);
  // Seed 002 sec. 2.1.2: T_carrier = -(1 + rho) T_ring, T_ring = -T_cyc / K_rc at the ring.
  EXPECT_NEAR(q[1], (1.0 + p_.rho) * t_cyc / p_.k_ring_crank, 1e-12);
  // And M^-1 Q: with the sun held by MG1 the sun does not accelerate only if the carrier
  // does not either, so check against the 2x2 solve.
  const auto a = accelerations(p_, DriveTorques{t_mg1, t_cyc, 0.0, q[1]});
  EXPECT_NEAR(a[0], 0.0, 1e-12);
  EXPECT_NEAR(a[1], 0.0, 1e-12);
}

// GIVEN the road load WHEN evaluated at rest, uphill and in a headwind THEN each part is Wilberts' formula (sec. 2.1.1) and the smooth total is continuous through zero speed
TEST_F(DrivetrainTest, RoadLoadParts) {
  const double mg = p_.mass_kg * p_.gravity_mps2;
  const double r = p_.wheel_radius_m;
  const double a = 0.1;
  const RoadLoad l = road_load(p_, 5.0, a, 3.0);
  EXPECT_NEAR(l.gravity_nm, mg * std::sin(a) * r, 1e-12);
  EXPECT_NEAR(l.rolling_static_nm, mg * p_.c_rolling * std::cos(a) * r, 1e-12);
  EXPECT_NEAR(l.rolling_viscous_nm, p_.c_rolling_viscous_ns_per_m * 5.0 * std::cos(a) * r, 1e-12);
  EXPECT_NEAR(l.aero_nm, 0.5 * p_.cx_area_m2 * p_.air_density_kgpm3 * 64.0 * r, 1e-12);
  // A tailwind faster than the bike pushes it.
  EXPECT_LT(road_load(p_, 2.0, 0.0, -5.0).aero_nm, 0.0);
  // At rest on the flat the smooth load is zero; it is continuous and monotonic around 0.
  EXPECT_EQ(load_torque_nm(p_, 0.0, 0.0), 0.0);
  double prev = load_torque_nm(p_, -0.1, 0.0);
  for (double v = -0.1; v <= 0.1; v += 1e-3) {
    const double now = load_torque_nm(p_, v, 0.0);
    EXPECT_GE(now, prev - 1e-12);
    EXPECT_LT(std::fabs(now - prev), 0.05);  // the band makes a 2 N m step a ramp
    prev = now;
  }
}

}  // namespace
}  // namespace ebike::cvt
