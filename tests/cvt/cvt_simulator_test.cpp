// ebike/cvt/simulator.hpp: determinism, the presets, measurements against the truth, the
// gradient profile, the fixed-gear ratio through the whole chain, and no NaN out whatever the
// command.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "ebike/cvt/simulator.hpp"

namespace ebike::cvt {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

class SimulatorTest : public ::testing::Test {
 protected:
  // The command that keeps MG1 at the speed it starts with (no control law).
  static Command hold_mg1(const Simulator& sim) {
    Command c;
    c.mg1_speed_target_rad_s = sim.truth().mg1_speed_rad_s;
    return c;
  }
  static double wrapped_error(double measured, double truth) {
    double e = std::fmod(measured - truth, kTwoPi);
    if (e > std::numbers::pi) e -= kTwoPi;
    if (e <= -std::numbers::pi) e += kTwoPi;
    return e;
  }
};

// GIVEN two simulators of the same scenario WHEN fed the same commands THEN every measurement and truth sample is bitwise identical, also after reset()
TEST_F(SimulatorTest, Deterministic) {
  Scenario sc = scenarios::start_from_standstill();
  sc.duration_s = 1.5;
  Simulator a(sc), b(sc);
  Command c;
  for (int i = 0; i < 1500; ++i) {
    c.mg1_speed_target_rad_s = 20.0 * std::sin(0.003 * i);
    const SimStep sa = a.step(c), sb = b.step(c);
    ASSERT_EQ(sa.measurement.mg1_torque_nm, sb.measurement.mg1_torque_nm);
    ASSERT_EQ(sa.measurement.mg1_speed_rad_s, sb.measurement.mg1_speed_rad_s);
    ASSERT_EQ(sa.measurement.crank_angle_rad, sb.measurement.crank_angle_rad);
    ASSERT_EQ(sa.truth.bike_speed_mps, sb.truth.bike_speed_mps);
    ASSERT_EQ(sa.truth.cyclist_torque_nm, sb.truth.cyclist_torque_nm);
  }
  EXPECT_TRUE(a.finished());
  const double end_speed = a.truth().bike_speed_mps;
  a.reset();
  EXPECT_EQ(a.time_s(), 0.0);
  for (int i = 0; i < 1500; ++i) {
    c.mg1_speed_target_rad_s = 20.0 * std::sin(0.003 * i);
    a.step(c);
  }
  EXPECT_EQ(a.truth().bike_speed_mps, end_speed);
}

// GIVEN each preset WHEN run for 1 s with MG1 held at its initial speed THEN the measurements agree with the truth within the sensor model (half a step on the angles, noise on the rest)
TEST_F(SimulatorTest, PresetsRunAndMeasurementsMatchTruth) {
  const Scenario presets[] = {scenarios::start_from_standstill(),
                              scenarios::stop_pedalling_at_speed(),
                              scenarios::standstill_foot_on_pedal(),
                              scenarios::backpedal_at_speed(), scenarios::uphill_constant()};
  for (const Scenario& sc : presets) {
    Simulator sim(sc);
    const Command c = hold_mg1(sim);
    for (int i = 0; i < 1000; ++i) {
      const SimStep s = sim.step(c);
      ASSERT_LE(std::fabs(wrapped_error(s.measurement.crank_angle_rad, s.truth.crank_angle_rad)),
                0.5 * kTwoPi / 100 + 1e-12)
          << sc.name;
      ASSERT_LE(std::fabs(wrapped_error(s.measurement.mg1_angle_rad, s.truth.mg1_angle_rad)),
                0.5 * kTwoPi / 48 + 1e-12)
          << sc.name;
      // Above 10 rpm only white noise: 6 sigma of sqrt(0.1) rad/s and sqrt(0.001) N m.
      if (std::fabs(s.truth.mg1_speed_rad_s) > 2.0) {
        ASSERT_LE(std::fabs(s.measurement.mg1_speed_rad_s - s.truth.mg1_speed_rad_s), 6 * 0.3163)
            << sc.name;
        ASSERT_LE(std::fabs(s.measurement.mg1_torque_nm - s.truth.mg1_torque_nm), 6 * 0.03163)
            << sc.name;
      }
      ASSERT_TRUE(s.measurement.mg2_valid);
      ASSERT_EQ(s.measurement.dt_s, sc.dt_s);
    }
  }
}

// GIVEN the cruise preset and MG1 held WHEN the rider pedals for 2 s THEN the bike speed barely changes, because the preset's torque is the one that holds 20 km/h
TEST_F(SimulatorTest, CruisePresetIsNearSteady) {
  Simulator sim(scenarios::stop_pedalling_at_speed());
  const double v0 = sim.truth().bike_speed_mps;
  EXPECT_NEAR(v0, 20.0 / 3.6, 1e-12);
  const Command c = hold_mg1(sim);
  for (int i = 0; i < 2000; ++i) {
    sim.step(c);
  }
  // Steady state needs T_cyc = K_rc / (1 + rho) * T_load: 1.77 N m for the 5.9 N m of load
  // at 20 km/h; the preset gives 3.4 * (1 - 70/150) = 1.81 N m. 0.1 N m at the wheel is
  // 0.04 m/s over 2 s with the 14 kg m^2 at the carrier; 2 % of v0 is a generous margin.
  EXPECT_NEAR(sim.truth().bike_speed_mps, v0, 0.02 * v0);
}

// GIVEN a braked bike with a foot on the pedal and MG1 held at zero speed (no control law) WHEN 2 s pass THEN the bike does not move, MG1 carries K_ms rho / K_rc of the foot's torque and the crank creeps only by what the speed loop's integrator needs
TEST_F(SimulatorTest, FootOnPedalHeldByMg1AndBrake) {
  Scenario sc = scenarios::standstill_foot_on_pedal();
  Simulator sim(sc);
  const double crank0 = sim.truth().crank_angle_rad;
  SimStep s;
  for (int i = 0; i < 2000; ++i) {
    s = sim.step(Command{});
  }
  EXPECT_EQ(s.truth.bike_speed_mps, 0.0);
  EXPECT_EQ(s.truth.chain_side, 1);
  const DrivetrainParams& d = sc.drivetrain;
  const double t_mg1 = d.k_mg1_sun * d.rho / d.k_ring_crank * s.truth.cyclist_torque_nm;
  EXPECT_NEAR(s.truth.mg1_torque_nm, t_mg1, 1e-3);
  // A speed loop holds speed, not position: its integrator reaches T_mg1 = Ki * integral of
  // the error = -Ki * dtheta_mg1, and with the carrier stuck the crank turns by
  // -rho K_ms / K_rc * dtheta_mg1 (Willis). Holding the crank still is the control law's job.
  const double creep = d.rho * d.k_mg1_sun / d.k_ring_crank * t_mg1 / sc.plant.mg1.ki_nm_per_rad;
  EXPECT_NEAR(s.truth.crank_angle_rad - crank0, creep, 1e-6);
}

// GIVEN the start preset with MG1 held at zero WHEN the rider pedals THEN the bike rides off in fixed gear: wheel / crank speed = K_rc / (1 + rho) = 0.301
TEST_F(SimulatorTest, FixedGearWithMg1AtZero) {
  Scenario sc = scenarios::start_from_standstill();
  Simulator sim(sc);
  SimStep s;
  for (int i = 0; i < 3000; ++i) {
    s = sim.step(Command{});
  }
  ASSERT_GT(s.truth.crank_speed_rad_s, 1.0);
  // MG1 is held by a PI loop, so the sun creeps by its speed error; 1 % covers it.
  EXPECT_NEAR(s.truth.wheel_speed_rad_s / s.truth.crank_speed_rad_s,
              sc.drivetrain.k_ring_crank / (1.0 + sc.drivetrain.rho), 0.01 * 0.301);
  EXPECT_GT(s.truth.rider_work_j, 0.0);
}

// GIVEN the backpedal preset with MG1 held at its speed WHEN the rider pushes backwards THEN the bike decelerates and MG1 generates (negative power): the regeneration case
TEST_F(SimulatorTest, BackpedalRegenerates) {
  Simulator sim(scenarios::backpedal_at_speed());
  const Command c = hold_mg1(sim);
  double v_at_2s = 0.0;
  for (int i = 0; i < 3000; ++i) {
    const SimStep s = sim.step(c);
    if (i == 1999) {
      v_at_2s = s.truth.bike_speed_mps;
    }
    // After the 0.2 s blend and before the decelerating wheel drags the crank backwards
    // (7.3 rad/s at 1.34 / K_rc * 3.5 rad/s^2 = 11.7 rad/s^2: about 0.6 s), the push is full,
    // and MG1 (within its limit) holds its speed, so the crank does not run away.
    if (s.truth.time_s > 2.2 && s.truth.time_s < 2.5) {
      ASSERT_LT(s.truth.cyclist_torque_nm, -14.0);
      ASSERT_NEAR(s.truth.mg1_speed_rad_s, c.mg1_speed_target_rad_s, 2.0);
      ASSERT_LT(s.truth.mg1_torque_nm * s.truth.mg1_speed_rad_s, -100.0);
    }
  }
  // -15 N m at the crank is (1 + rho) / K_rc * 15 = 50 N m at the wheel, 3.5 rad/s^2 on
  // M22 = 14.2 kg m^2: 1.2 m/s^2. The cadence feedback fades the push once the crank runs
  // backwards, so ask only for a quarter of that over the second.
  EXPECT_LT(sim.truth().bike_speed_mps, v_at_2s - 0.3);
}

// GIVEN the uphill preset with MG1 held WHEN the rider pedals 2 s THEN the speed barely changes, because the preset's torque is the one that holds 12 km/h on 5 %
TEST_F(SimulatorTest, UphillPresetIsNearSteady) {
  Simulator sim(scenarios::uphill_constant());
  const double v0 = sim.truth().bike_speed_mps;
  const Command c = hold_mg1(sim);
  for (int i = 0; i < 2000; ++i) {
    sim.step(c);
  }
  // Needed: K_rc / (1 + rho) * 20.7 N m = 6.25 N m at the crank; given 12 * (1 - 70/150) =
  // 6.4 N m. The 0.5 N m excess at the wheel is 0.012 m/s^2: 0.025 m/s over 2 s; the torque
  // ripple at twice the crank frequency averages out. 3 % of v0 is a generous margin.
  EXPECT_NEAR(sim.truth().bike_speed_mps, v0, 0.03 * v0);
  EXPECT_GT(sim.truth().distance_m, 0.97 * 2.0 * v0);
}

// GIVEN a pedalling rider WHEN the truth reports the rider's waveform in the estimator's parameters THEN the Deruyter formula with them at the crank angle of the tick's start gives the applied torque
TEST_F(SimulatorTest, TruthEquivalentReproducesRiderTorque) {
  Simulator sim(scenarios::start_from_standstill());
  Command c;
  double crank_at_start = sim.truth().crank_angle_rad;
  for (int i = 0; i < 2000; ++i) {
    c.mg1_speed_target_rad_s = 0.02 * i;
    const SimStep s = sim.step(c);
    const DeruyterEquivalent& e = s.truth.cyclist_equivalent;
    const double deruyter =
        e.max_nm * (0.5 * std::sin(2.0 * crank_at_start + e.phase_rad) + 0.5) + e.offset_nm;
    // Exact while one segment is active: check after the 0.5 s blend from coasting.
    if (s.truth.time_s > 1.0) {
      ASSERT_NEAR(deruyter, s.truth.cyclist_torque_nm, 1e-9) << "tick " << i;
    }
    crank_at_start = s.truth.crank_angle_rad;
  }
  EXPECT_GT(sim.truth().bike_speed_mps, 0.5);
}

// GIVEN a gradient profile in distance or time WHEN evaluated THEN it interpolates linearly and is constant beyond its ends
TEST_F(SimulatorTest, GradientProfile) {
  GradientProfile g;
  g.axis = GradientProfile::Axis::kDistance;
  g.then(10.0, 0.0).then(20.0, 0.1).then(30.0, -0.05);
  EXPECT_EQ(gradient_at(g, 99.0, 0.0), 0.0);
  EXPECT_NEAR(gradient_at(g, 0.0, 15.0), 0.05, 1e-12);
  EXPECT_NEAR(gradient_at(g, 0.0, 25.0), 0.025, 1e-12);
  EXPECT_EQ(gradient_at(g, 0.0, 1e9), -0.05);
  g.axis = GradientProfile::Axis::kTime;
  EXPECT_NEAR(gradient_at(g, 12.5, 0.0), 0.025, 1e-12);
  EXPECT_EQ(gradient_at(GradientProfile{}, 5.0, 5.0), 0.0);
  EXPECT_EQ(gradient_at(g, std::numeric_limits<double>::quiet_NaN(), 0.0), 0.0);
  Scenario sc = scenarios::uphill_constant();
  Simulator sim(sc);
  EXPECT_NEAR(sim.step(hold_mg1(sim)).truth.gradient_rad, std::atan(0.05), 1e-15);
}

// GIVEN the MG2-less variant WHEN MG2 torque is commanded THEN the measurement says MG2 is invalid and MG2 produces nothing
TEST_F(SimulatorTest, Mg2AbsentVariant) {
  Scenario sc = scenarios::stop_pedalling_at_speed();
  sc.drivetrain.mg2_fitted = false;
  Simulator sim(sc);
  Command c = hold_mg1(sim);
  c.mg2_torque_target_nm = 30.0;
  for (int i = 0; i < 100; ++i) {
    const SimStep s = sim.step(c);
    ASSERT_FALSE(s.measurement.mg2_valid);
    ASSERT_EQ(s.truth.mg2_torque_nm, 0.0);
    ASSERT_EQ(s.truth.mg2_torque_target_nm, 0.0);
  }
}

// GIVEN NaN, infinite and huge commands WHEN the simulator steps 1 s THEN every measurement and truth value stays finite and the speed bounded
TEST_F(SimulatorTest, NoNanOnExtremeCommands) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const double vals[] = {nan, inf, -inf, 1e300, -1e300, 0.0};
  Simulator sim(scenarios::start_from_standstill());
  for (int i = 0; i < 1000; ++i) {
    const Command c{vals[i % 6], vals[(i / 6) % 6]};
    const SimStep s = sim.step(c);
    const Measurement& m = s.measurement;
    const Truth& t = s.truth;
    for (double v : {m.crank_angle_rad, m.mg1_angle_rad, m.mg1_speed_rad_s, m.mg1_torque_nm,
                     m.mg2_torque_nm, t.bike_speed_mps, t.crank_speed_rad_s, t.mg1_speed_rad_s,
                     t.mg1_torque_nm, t.mg2_torque_nm, t.cyclist_torque_nm, t.load_torque_nm,
                     t.mg1_speed_target_rad_s, t.mg2_torque_target_nm}) {
      ASSERT_TRUE(std::isfinite(v)) << "tick " << i;
    }
    ASSERT_LT(std::fabs(t.bike_speed_mps), 30.0);
  }
}

}  // namespace
}  // namespace ebike::cvt
