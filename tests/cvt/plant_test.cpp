// ebike/cvt/plant.hpp: energy of the rigid model, the work-energy balance, static
// equilibrium of MG1, the chain freeplay dead band, the MG1 PI loop (tracking, limits), MG2
// (lag, limit, absent variant), Coulomb friction, and no NaN whatever the inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "ebike/cvt/plant.hpp"

namespace ebike::cvt {
namespace {

constexpr double kDt = 1.0e-3;

class PlantTest : public ::testing::Test {
 protected:
  // No road load of any kind: what is left is the drivetrain.
  static DrivetrainParams lossless() {
    DrivetrainParams d;
    d.c_rolling = 0.0;
    d.c_rolling_viscous_ns_per_m = 0.0;
    d.cx_area_m2 = 0.0;
    return d;
  }
  static PlantParams free_mg1(double freeplay_rad) {
    PlantParams p;
    p.mg1.kp_nm_per_rad_s = 0.0;  // no torque at all from MG1
    p.mg1.ki_nm_per_rad = 0.0;
    p.chain_freeplay_rad = freeplay_rad;
    return p;
  }
  static void run(Plant& plant, const PlantInput& in, double seconds) {
    const int n = static_cast<int>(std::lround(seconds / kDt));
    for (int i = 0; i < n; ++i) {
      plant.step(in, kDt);
    }
  }
  static double holding_torque_nm(const DrivetrainParams& d, double t_cyc) {
    return d.k_mg1_sun * d.rho / d.k_ring_crank * t_cyc;
  }
};

// GIVEN the rigid drivetrain moving with no load, no motor torque and no rider WHEN it runs 2 s THEN its kinetic energy stays constant to rounding
TEST_F(PlantTest, RigidModelConservesKineticEnergy) {
  Plant plant(lossless(), free_mg1(0.0));
  PlantInitial init;
  init.speed_mps = 6.0;
  init.crank_rad_s = 5.0;  // MG1 then spins at what Willis demands
  plant.reset(init);
  const double e0 = plant.kinetic_energy_j();
  ASSERT_GT(e0, 100.0);
  PlantInput in;
  in.mg1_speed_target_rad_s = 123.0;  // ignored: the PI gains are zero
  run(plant, in, 2.0);
  // No force: the symplectic update leaves every speed unchanged, so only rounding remains.
  EXPECT_NEAR(plant.kinetic_energy_j(), e0, 1e-12 * e0);
  EXPECT_NEAR(
      plant.kinetic_energy_j(),
      kinetic_energy_j(plant.drivetrain(), plant.state().sun_rad_s, plant.state().carrier_rad_s),
      1e-12 * e0);
}

// GIVEN the rigid drivetrain, no load and MG1 free WHEN the rider pushes a constant torque for 0.5 s THEN the kinetic energy gained equals the rider's work T * crank angle within the integrator's bound
TEST_F(PlantTest, WorkEnergyBalanceWithRiderTorque) {
  Plant plant(lossless(), free_mg1(0.0));
  plant.reset(PlantInitial{});
  PlantInput in;
  in.cyclist_torque_nm = 10.0;
  const double crank0 = plant.state().crank_rad;
  run(plant, in, 0.5);
  const double gained = plant.kinetic_energy_j();
  ASSERT_GT(gained, 1.0);
  // The plant's ledger uses the mean speed of each substep, which is exact for the
  // symplectic velocity update (dKE = Q . (w0 + w1) / 2 h).
  EXPECT_NEAR(gained, plant.state().rider_work_j, 1e-9 * gained);
  // Independently: work = T * (crank angle travelled). The position update uses the new
  // speed, so the angle exceeds the integral of the mean speed by h/2 * (sum of speed
  // increments) = h/2 * w_crank(end): |error| <= T * h/2 * |w_crank|.
  const double h = kDt / plant.params().substeps;
  const double work = in.cyclist_torque_nm * (plant.state().crank_rad - crank0);
  EXPECT_NEAR(gained, work,
              in.cyclist_torque_nm * 0.5 * h * std::fabs(plant.state().crank_rad_s) * 1.0001);
  EXPECT_EQ(plant.state().mg1_work_j, 0.0);
}

// GIVEN a braked bike with MG1 holding zero speed WHEN the rider leans 20 N m on the crank THEN MG1's torque settles at K_ms rho / K_rc * T_cyc and nothing moves
TEST_F(PlantTest, StaticEquilibriumMg1FeelsRiderTorque) {
  Plant plant(DrivetrainParams{}, PlantParams{});
  PlantInitial init;
  init.chain_gap_rad = 1.0;  // clamped to +b/2: driving side taken up
  plant.reset(init);
  PlantInput in;
  in.cyclist_torque_nm = 20.0;
  in.brake_force_n = 1000.0;  // 350 N m at the wheel > (1 + rho) / K_rc * 20 = 66 N m
  run(plant, in, 1.0);
  const double expected = holding_torque_nm(plant.drivetrain(), 20.0);
  // The PI integrator converges as exp(-t Ki / Kp) ~ exp(-31) after 1 s; 1e-6 N m leaves
  // room for the rounding of the stuck-sun loop.
  EXPECT_NEAR(plant.state().mg1_torque_nm, expected, 1e-6);
  EXPECT_EQ(plant.state().carrier_rad_s, 0.0);  // Coulomb stick is exact
  EXPECT_NEAR(plant.state().sun_rad_s, 0.0, 1e-6);
  EXPECT_EQ(plant.state().chain_side, 1);
}

// GIVEN a braked bike, MG1 holding zero and the chain centred in its freeplay WHEN the rider pushes forward then backward THEN the crank turns freely until the gap reaches +b/2, then -b/2, with no MG1 reaction while the chain is slack
TEST_F(PlantTest, FreeplayDeadBand) {
  PlantParams params;
  const double b = params.chain_freeplay_rad;
  Plant plant(DrivetrainParams{}, params);
  plant.reset(PlantInitial{});
  ASSERT_EQ(plant.state().chain_side, 0);
  const double crank0 = plant.state().crank_rad;
  const double sun0 = plant.state().sun_rad;
  PlantInput in;
  in.brake_force_n = 1000.0;
  in.cyclist_torque_nm = 2.0;
  // Free travel of b/2 = 1/2 (T / J_k) t^2 takes sqrt(b J_k / T) = 51 ms; check at 20 ms.
  run(plant, in, 0.02);
  EXPECT_EQ(plant.state().chain_side, 0);
  EXPECT_EQ(plant.state().mg1_torque_nm, 0.0);  // nothing reaches the sun
  EXPECT_EQ(plant.state().sun_rad, sun0);
  // Free crank: theta = 1/2 T / J_k t^2 (semi-implicit Euler: + T / J_k h t / 2).
  const double t = 0.02, h = 1e-3 / params.substeps;
  const double a = 2.0 / plant.drivetrain().j_crank_kgm2;
  EXPECT_NEAR(plant.state().crank_rad - crank0, 0.5 * a * t * t, 0.5 * a * h * t * 1.0001);
  run(plant, in, 0.5);
  EXPECT_EQ(plant.state().chain_side, 1);
  EXPECT_NEAR(plant.chain_gap_rad(), 0.5 * b, 1e-12);
  EXPECT_NEAR(plant.state().mg1_torque_nm, holding_torque_nm(plant.drivetrain(), 2.0), 1e-3);
  in.cyclist_torque_nm = -2.0;
  run(plant, in, 0.02);
  EXPECT_EQ(plant.state().chain_side, 0);  // released at once: the chain cannot pull
  EXPECT_LT(plant.chain_gap_rad(), 0.5 * b);
  run(plant, in, 1.0);
  EXPECT_EQ(plant.state().chain_side, -1);
  EXPECT_NEAR(plant.chain_gap_rad(), -0.5 * b, 1e-12);
  EXPECT_NEAR(plant.state().mg1_torque_nm, holding_torque_nm(plant.drivetrain(), -2.0), 1e-3);
}

// GIVEN a lossless bike with MG1 free and the chain slack WHEN a short push sends the crank across the freeplay THEN the take-up is a plastic impact: kinetic energy only drops, once, and the crank then moves with the ring
TEST_F(PlantTest, ChainTakeUpIsPlasticImpact) {
  Plant plant(lossless(), free_mg1(0.035));
  PlantInitial init;
  init.speed_mps = 3.0;
  init.crank_rad_s = 4.0;
  plant.reset(init);
  ASSERT_EQ(plant.state().chain_side, 0);
  PlantInput push;
  push.cyclist_torque_nm = 5.0;
  plant.step(push, kDt);  // 1 ms: 0.033 rad/s of relative crank speed, still slack
  ASSERT_EQ(plant.state().chain_side, 0);
  double e_prev = plant.kinetic_energy_j();
  int drops = 0;
  for (int i = 0; i < 1000; ++i) {
    plant.step(PlantInput{}, kDt);
    const double e = plant.kinetic_energy_j();
    // No force acts: between impacts every body keeps its speed (energy constant to
    // rounding); an impact only removes the relative energy 1/2 v_g^2 / (G D^-1 G^T).
    ASSERT_LE(e, e_prev * (1.0 + 1e-12)) << "tick " << i;
    drops += e < e_prev * (1.0 - 1e-12) ? 1 : 0;
    e_prev = e;
  }
  EXPECT_EQ(drops, 1);
  EXPECT_EQ(plant.state().chain_side, 1);
  const PlantState& s = plant.state();
  EXPECT_NEAR(s.crank_rad_s, crank_speed(plant.drivetrain(), s.sun_rad_s, s.carrier_rad_s), 1e-9);
}

// GIVEN a braked bike WHEN MG1 is asked for 50 rad/s THEN the PI loop settles on it with no steady-state error and its torque stays within the limit
TEST_F(PlantTest, Mg1PiTracksSpeed) {
  // A taut chain: with freeplay and no rider the crank rattles between the stops.
  PlantParams params;
  params.chain_freeplay_rad = 0.0;
  Plant plant(DrivetrainParams{}, params);
  plant.reset(PlantInitial{});
  PlantInput in;
  in.brake_force_n = 1000.0;
  in.mg1_speed_target_rad_s = 50.0;
  run(plant, in, 1.0);
  // Integral action: the only load is the crank's leg inertia, so the error decays to zero,
  // at the loop's slowest pole: J s^2 + Kp s + Ki = 0 with J = 8.2e-3 kg m^2 at the MG1
  // shaft gives Re(s) = -Kp / 2J = -55 /s, so 1e-6 of the step is left well before 1 s.
  EXPECT_NEAR(plant.mg1_speed_rad_s(), 50.0, 50.0 * 1e-6);
  EXPECT_EQ(plant.state().carrier_rad_s, 0.0);
  // The crank then turns backwards at -rho K_ms / K_rc * w_mg1 (carrier held).
  const DrivetrainParams& d = plant.drivetrain();
  EXPECT_NEAR(plant.state().crank_rad_s, -d.rho * d.k_mg1_sun / d.k_ring_crank * 50.0, 1e-4);
}

// GIVEN the MG1 limit model WHEN evaluated THEN it is the stall torque at rest, the 750 W cap in the middle, zero at no-load speed, and symmetric
TEST_F(PlantTest, Mg1TorqueLimitShape) {
  const Mg1Params m;
  EXPECT_DOUBLE_EQ(mg1_torque_limit_nm(m, 0.0), m.stall_torque_nm);
  EXPECT_DOUBLE_EQ(mg1_torque_limit_nm(m, 200.0), 750.0 / 200.0);
  EXPECT_DOUBLE_EQ(mg1_torque_limit_nm(m, -200.0), 750.0 / 200.0);
  EXPECT_DOUBLE_EQ(mg1_torque_limit_nm(m, 20.0), m.stall_torque_nm * (1.0 - 20.0 / 418.879));
  EXPECT_EQ(mg1_torque_limit_nm(m, m.no_load_speed_rad_s), 0.0);
  EXPECT_EQ(mg1_torque_limit_nm(m, std::numeric_limits<double>::quiet_NaN()), m.stall_torque_nm);
}

// GIVEN a braked bike WHEN MG1 is asked for an absurd speed THEN the target is clamped to 95 % of no-load speed, the torque never exceeds the speed-dependent limit and the power never exceeds 750 W
TEST_F(PlantTest, Mg1PiRespectsLimits) {
  Plant plant(DrivetrainParams{}, PlantParams{});
  plant.reset(PlantInitial{});
  PlantInput in;
  in.brake_force_n = 1000.0;
  in.mg1_speed_target_rad_s = 1.0e9;
  EXPECT_DOUBLE_EQ(sanitised(plant.params(), in).mg1_speed_target_rad_s,
                   plant.params().mg1.max_speed_rad_s);
  double peak_speed = 0.0;
  for (int i = 0; i < 2000; ++i) {
    plant.step(in, kDt);
    // The last substep's torque against the limit at the speed it was computed at.
    const double t = std::fabs(plant.state().mg1_torque_nm);
    const double w = plant.state().mg1_limit_speed_rad_s;
    ASSERT_LE(t, mg1_torque_limit_nm(plant.params().mg1, w) + 1e-12);
    ASSERT_LE(t * std::fabs(w), 750.0 * (1.0 + 1e-12));
    peak_speed = std::fmax(peak_speed, plant.mg1_speed_rad_s());
  }
  EXPECT_GT(peak_speed, 0.9 * plant.params().mg1.max_speed_rad_s);
  // No external drive: MG1 cannot pass its no-load speed, where its torque vanishes.
  EXPECT_LT(peak_speed, plant.params().mg1.no_load_speed_rad_s);
}

// GIVEN a braked bike and MG1 asked for an absurd speed WHEN the command caps MG1's torque at 2 N·m,
// then 0.5 N·m THEN the PI loop's torque and its integrator never exceed the cap, and the cap is
// what binds (the torque sits on it: the speed error is far beyond what 2 N·m closes)
TEST_F(PlantTest, Mg1PiClampsToTheCommandsCap) {
  for (const double cap : {2.0, 0.5}) {
    Plant plant(DrivetrainParams{}, PlantParams{});
    plant.reset(PlantInitial{});
    PlantInput in;
    in.brake_force_n = 1000.0;
    in.mg1_speed_target_rad_s = 1.0e9;
    in.mg1_torque_limit_nm = cap;
    for (int i = 0; i < 500; ++i) {
      plant.step(in, kDt);
      ASSERT_LE(std::fabs(plant.state().mg1_torque_nm), cap) << i;
      ASSERT_LE(std::fabs(plant.state().mg1_integrator_nm), cap) << i;
    }
    EXPECT_EQ(plant.state().mg1_torque_nm, cap);
  }
}

// GIVEN a braked bike, MG1 asked for 100 rad/s WHEN the cap is 0 for 0.5 s THEN MG1 gives exactly
// no torque, nothing moves, and the integrator stays at 0 (without the anti-windup it would hold
// Ki e t = 28 x 100 x 0.5 = 1400 N·m); WHEN the cap then rises by 0.06 N·m per tick (the limiter's
// 12 N·m per 200 ms) THEN the torque never exceeds the cap of its tick: no kick beyond the slew
TEST_F(PlantTest, Mg1CapZeroFreesMg1WithoutWindUp) {
  PlantParams params;
  params.chain_freeplay_rad = 0.0;
  Plant plant(DrivetrainParams{}, params);
  plant.reset(PlantInitial{});
  PlantInput in;
  in.brake_force_n = 1000.0;
  in.mg1_speed_target_rad_s = 100.0;
  in.mg1_torque_limit_nm = 0.0;
  for (int i = 0; i < 500; ++i) {
    plant.step(in, kDt);
    ASSERT_EQ(plant.state().mg1_torque_nm, 0.0) << i;
    ASSERT_EQ(plant.state().mg1_integrator_nm, 0.0) << i;
  }
  EXPECT_EQ(plant.mg1_speed_rad_s(), 0.0);
  EXPECT_EQ(plant.state().crank_rad_s, 0.0);
  EXPECT_EQ(plant.state().mg1_work_j, 0.0);
  for (int i = 1; i <= 200; ++i) {
    in.mg1_torque_limit_nm = 0.06 * i;
    plant.step(in, kDt);
    ASSERT_LE(std::fabs(plant.state().mg1_torque_nm), in.mg1_torque_limit_nm) << i;
    ASSERT_LE(std::fabs(plant.state().mg1_integrator_nm), in.mg1_torque_limit_nm) << i;
    if (i == 1) {
      // Kp e = 90 N·m asked: the first tick gives the cap, and the integrator has not moved.
      EXPECT_EQ(plant.state().mg1_torque_nm, 0.06);
      EXPECT_EQ(plant.state().mg1_integrator_nm, 0.0);
    }
  }
}

// GIVEN MG1 torque caps that are NaN, +-inf, negative, 0, 5 and 1e300 WHEN sanitised THEN a cap that
// is not a finite non-negative number leaves MG1 free (0), 5 stays 5 and 1e300 is "no cap"
TEST_F(PlantTest, Mg1CapSanitisedTowardsNoTorque) {
  const PlantParams p;
  auto cap = [&p](double c) {
    PlantInput in;
    in.mg1_torque_limit_nm = c;
    return sanitised(p, in).mg1_torque_limit_nm;
  };
  EXPECT_EQ(cap(std::numeric_limits<double>::quiet_NaN()), 0.0);
  EXPECT_EQ(cap(std::numeric_limits<double>::infinity()), 0.0);
  EXPECT_EQ(cap(-std::numeric_limits<double>::infinity()), 0.0);
  EXPECT_EQ(cap(-1.0), 0.0);
  EXPECT_EQ(cap(0.0), 0.0);
  EXPECT_EQ(cap(5.0), 5.0);
  EXPECT_EQ(cap(1e300), kMg1TorqueNoCapNm);
  EXPECT_EQ(PlantInput{}.mg1_torque_limit_nm, kMg1TorqueNoCapNm);  // default: no cap
}

// GIVEN MG2 fitted WHEN a torque step is commanded at rest THEN it follows the first-order lag and saturates at its limit; GIVEN MG2 absent THEN it never produces torque
TEST_F(PlantTest, Mg2LagLimitAndAbsentVariant) {
  DrivetrainParams d;
  PlantParams params;
  Plant plant(d, params);
  plant.reset(PlantInitial{});
  PlantInput in;
  in.brake_force_n = 1500.0;  // keep the wheel at rest so the power cap stays out
  in.mg2_torque_target_nm = 20.0;
  plant.step(in, kDt);
  const double tau = params.mg2.time_constant_s;
  EXPECT_NEAR(plant.state().mg2_torque_nm, 20.0 * (1.0 - std::exp(-kDt / tau)), 1e-9);
  in.mg2_torque_target_nm = 1.0e6;
  run(plant, in, 0.05);
  EXPECT_NEAR(plant.state().mg2_torque_nm, params.mg2.max_torque_nm, 1e-9);

  d.mg2_fitted = false;
  Plant absent(d, params);
  absent.reset(PlantInitial{});
  in.brake_force_n = 0.0;
  in.mg2_torque_target_nm = 30.0;
  run(absent, in, 0.1);
  EXPECT_EQ(absent.state().mg2_torque_nm, 0.0);
  EXPECT_EQ(absent.state().mg2_work_j, 0.0);
}

// GIVEN a bike at rest on the flat WHEN MG2 pushes less than the static rolling resistance THEN it does not creep; WHEN it pushes more THEN it moves
TEST_F(PlantTest, StaticRollingResistanceSticks) {
  Plant plant(DrivetrainParams{}, PlantParams{});
  plant.reset(PlantInitial{});
  const DrivetrainParams& d = plant.drivetrain();
  const double static_nm = d.mass_kg * d.gravity_mps2 * d.c_rolling * d.wheel_radius_m;
  PlantInput in;
  in.mg2_torque_target_nm = 0.9 * static_nm;
  run(plant, in, 0.5);
  EXPECT_EQ(plant.state().carrier_rad_s, 0.0);
  EXPECT_EQ(plant.state().distance_m, 0.0);
  in.mg2_torque_target_nm = 2.0 * static_nm;
  run(plant, in, 0.5);
  EXPECT_GT(plant.bike_speed_mps(), 0.0);
}

// GIVEN a gradient WHEN the bike is left free with MG1 holding zero THEN it rolls back at g sin(alpha) reduced by the inertia of the drivetrain
TEST_F(PlantTest, RollsBackDownhill) {
  DrivetrainParams d = lossless();
  PlantParams params;
  params.chain_freeplay_rad = 0.0;
  Plant plant(d, params);
  plant.reset(PlantInitial{});
  PlantInput in;
  in.gradient_rad = 0.05;
  run(plant, in, 0.5);
  // MG1 holds the sun still (nearly: the PI needs a small error to act), so the only
  // moving inertia is M22 on the carrier: a = -r * m g sin(a) r / M22.
  const MassMatrix m = mass_matrix(d);
  const double accel =
      -d.wheel_radius_m * d.mass_kg * d.gravity_mps2 * std::sin(0.05) * d.wheel_radius_m / m.m22;
  EXPECT_NEAR(plant.bike_speed_mps(), accel * 0.5, 0.01 * std::fabs(accel * 0.5));
}

// GIVEN NaN, infinite and huge values in every input and in dt WHEN the plant steps THEN every state stays finite and bounded
TEST_F(PlantTest, NoNanOnExtremeInputs) {
  Plant plant(DrivetrainParams{}, PlantParams{});
  PlantInitial init;
  init.speed_mps = std::numeric_limits<double>::quiet_NaN();
  init.crank_rad_s = 1e300;
  plant.reset(init);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const double vals[] = {nan, inf, -inf, 1e300, -1e300, 0.0, 1e-300};
  int k = 0;
  for (int i = 0; i < 3000; ++i) {
    PlantInput in;
    in.cyclist_torque_nm = vals[k++ % 7];
    in.mg1_speed_target_rad_s = vals[k++ % 7];
    in.mg2_torque_target_nm = vals[k++ % 7];
    in.gradient_rad = vals[k++ % 7];
    in.headwind_mps = vals[k++ % 7];
    in.brake_force_n = vals[k++ % 7];
    in.mg1_torque_limit_nm = vals[(k + 3) % 7];  // not k++: seven fields would freeze the rotation
    plant.step(in, (i % 50 == 0) ? vals[k % 7] : kDt);
    const PlantState& s = plant.state();
    for (double v :
         {s.sun_rad, s.carrier_rad, s.crank_rad, s.sun_rad_s, s.carrier_rad_s, s.crank_rad_s,
          s.mg1_torque_nm, s.mg2_torque_nm, s.distance_m, s.rider_work_j, s.chain_torque_nm}) {
      ASSERT_TRUE(std::isfinite(v)) << "tick " << i;
    }
    ASSERT_LT(std::fabs(s.carrier_rad_s), 1e3);
    ASSERT_LE(std::fabs(s.mg1_torque_nm), plant.params().mg1.stall_torque_nm);
  }
}

}  // namespace
}  // namespace ebike::cvt
