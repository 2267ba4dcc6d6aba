// Unit tests of the float CVT cadence / support law (ebike/cvt/control.hpp, seed 002 sec. 3.3).
// Expected values come from the seed's formulas and the drivetrain's Willis relation
// (drivetrain.hpp), evaluated here independently of the law's precomputed constants.
#include "ebike/cvt/control.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <random>

namespace ebike::cvt {
namespace {

constexpr double kRpm = 2.0 * 3.14159265358979323846 / 60.0;

class CadenceControllerTest : public ::testing::Test {
 protected:
  CadenceControlParams p{};
  const DrivetrainParams& d = p.drivetrain;

  // A plausible Estimate at bike speed v with the crank at crank_rad_s and MG1 at the speed
  // Willis gives for them; the rider's torque is steady (envelope = torque).
  Estimate at(double v_mps, double torque_nm, double crank_rad_s = 0.0) const {
    Estimate e{};
    e.valid = true;
    e.mode = std::fabs(v_mps) < 0.05 ? EstimatorMode::kStandstill : EstimatorMode::kSine;
    e.bike_speed_mps = v_mps;
    e.wheel_speed_rad_s = v_mps / d.wheel_radius_m;
    e.crank_speed_rad_s = crank_rad_s;
    e.mg1_speed_rad_s = willis_mg1(e.wheel_speed_rad_s, crank_rad_s);
    e.cyclist_torque_nm = torque_nm;
    e.cyclist_offset_nm = torque_nm;
    e.cyclist_max_nm = 0.0;
    return e;
  }
  // Willis (seed 002 sec. 2.1.2): K_rc w_crank + rho K_ms w_mg1 = (1 + rho) w_wheel.
  double willis_mg1(double wheel, double crank) const {
    return ((1.0 + d.rho) * wheel - d.k_ring_crank * crank) / (d.rho * d.k_mg1_sun);
  }
  double crank_from(double wheel, double mg1) const {
    return ((1.0 + d.rho) * wheel - d.rho * d.k_mg1_sun * mg1) / d.k_ring_crank;
  }
  double mg1_sat() const { return p.mg1_speed_saturation * p.mg1_max_speed_rad_s; }
  // The rider's torque on MG1 at steady state (drivetrain.hpp): K_ms rho / K_rc T_cyc.
  double induced(double torque) const { return d.k_mg1_sun * d.rho / d.k_ring_crank * torque; }
  double wheel_gain() const { return (1.0 + d.rho) / d.k_ring_crank; }
  // Ticks until the stop filter, from s0 (clipped at T_threshold), reaches stop_torque_nm on an
  // envelope of `to`: s_k = T + (s0 - T)(1 - alpha)^k, T = min(to, T_threshold).
  int stop_detect_ticks(double s0, double to) const {
    const double t = std::min(to, p.torque_threshold_nm);
    const double alpha = p.dt_s / p.stop_filter_tau_s;
    return static_cast<int>(
        std::ceil(std::log((p.stop_torque_nm - t) / (s0 - t)) / std::log(1.0 - alpha)));
  }
  // Runs n ticks on the same Estimate, returns the last command.
  static Command run(CadenceController& c, const Estimate& e, int n) {
    Command out{};
    for (int i = 0; i < n; ++i) out = c.step(e);
    return out;
  }
};

// GIVEN the seed's prototype gears WHEN the law holds 70 rpm at 3 m/s THEN its MG1 target is the
// speed at which drivetrain.hpp's crank_to_wheel_ratio gives exactly wheel / crank
TEST_F(CadenceControllerTest, SteadyStateTargetSatisfiesWillis) {
  CadenceController c(p);
  const Estimate e = at(3.0, 20.0, p.omega_opt_rad_s);
  const Command cmd = run(c, e, 6000);
  EXPECT_NEAR(c.status().crank_target_rad_s, p.omega_opt_rad_s, 1e-12);
  EXPECT_NEAR(crank_to_wheel_ratio(d, cmd.mg1_speed_target_rad_s, p.omega_opt_rad_s),
              e.wheel_speed_rad_s / p.omega_opt_rad_s, 1e-12);
}

// GIVEN 70 rpm and the 200 rpm MG1 points of seed 002 sec. 3.3.3 WHEN the crank target is
// mapped to MG1 THEN K_crank,wheel = 0.497 / 0.301 / 0.105 as the seed computes
TEST_F(CadenceControllerTest, WillisMapReproducesSeedGearRatios) {
  CadenceControlParams q = p;
  q.v_switch_mps = 0.1;  // C_v = 1 at these low speeds, so the law asks for 70 rpm
  q.omega_opt_rad_s = 70.0 * kRpm;
  for (const auto& [mg1_rpm, k] : {std::pair{200.0, 0.497}, {0.0, 0.301}, {-200.0, 0.105}}) {
    const double wheel = k * q.omega_opt_rad_s;
    CadenceController c(q);
    const Command cmd = run(c, at(wheel * d.wheel_radius_m, 20.0, q.omega_opt_rad_s), 6000);
    ASSERT_NEAR(c.status().crank_target_rad_s, q.omega_opt_rad_s, 1e-12);
    // The seed prints K to 3 digits, truncated (-200 rpm gives K = 0.1057, printed 0.105): +-0.001
    // in K is +-0.001 w_crank (1 + rho) / (rho K_ms) = 0.107 rad/s = 1.02 rpm of MG1.
    EXPECT_NEAR(cmd.mg1_speed_target_rad_s, mg1_rpm * kRpm, 1.03 * kRpm) << k;
  }
}

// GIVEN the bike below v_fix WHEN the rider pushes nothing THEN C_T = 1 and the crank follows the
// bike like a fixed gear: omega_opt * v / v_switch (seed 002 sec. 3.3.2)
TEST_F(CadenceControllerTest, FixedGearBelowVfix) {
  CadenceController c(p);
  const double v = 0.8;
  run(c, at(v, 0.0), 3000);
  EXPECT_DOUBLE_EQ(c.status().c_t, 1.0);
  EXPECT_NEAR(c.status().crank_target_rad_s, p.omega_opt_rad_s * v / p.v_switch_mps, 1e-12);
  // Rolling backwards: the pedals go back with the bike.
  CadenceController b(p);
  run(b, at(-0.5, 0.0), 3000);
  EXPECT_NEAR(b.status().crank_target_rad_s, -p.omega_opt_rad_s * 0.5 / p.v_switch_mps, 1e-12);
}

// GIVEN speed above v_switch WHEN the envelope is halfway between T_threshold and T_full THEN
// C_T = 0.5 and the crank runs at half the optimal cadence
TEST_F(CadenceControllerTest, TorqueScalingIsLinear) {
  CadenceController c(p);
  const double t_half = 0.5 * (p.torque_threshold_nm + p.torque_full_nm);
  run(c, at(5.0, t_half), 6000);
  EXPECT_NEAR(c.status().c_t, 0.5, 1e-12);
  EXPECT_NEAR(c.status().crank_target_rad_s, 0.5 * p.omega_opt_rad_s, 1e-12);
  // A lower envelope takes over once the crank has turned through the rest of this half-turn and
  // the next one (the stroke-envelope hold): two half-turn crossings.
  Estimate low = at(5.0, p.torque_threshold_nm);
  low.crank_angle_rad = 3.14159265358979323846 + 0.1;
  run(c, low, 10);
  EXPECT_NEAR(c.status().c_t, 0.5, 1e-12);
  low.crank_angle_rad = 0.1;
  run(c, low, 1000);
  EXPECT_DOUBLE_EQ(c.status().c_t, 0.0);
}

// GIVEN a stroke whose envelope peaks at 8 N·m in one crank half-turn and dips to 1.5 N·m WHEN the
// dip lasts into the next half-turn THEN C_T keeps using the 8 N·m peak (seed 002 sec. 3.3.2: the
// envelope connects the peaks); once a whole half-turn passed without it, the envelope is 1.5
TEST_F(CadenceControllerTest, StrokeEnvelopeHeldOverHalfTurn) {
  CadenceController c(p);
  const double pi = 3.14159265358979323846;
  Estimate e = at(5.0, 8.0);
  e.crank_angle_rad = 0.5;
  run(c, e, 20);
  EXPECT_DOUBLE_EQ(c.status().envelope_nm, 8.0);
  e.cyclist_torque_nm = e.cyclist_offset_nm = 1.5;
  e.crank_angle_rad = 2.9;
  run(c, e, 20);
  EXPECT_DOUBLE_EQ(c.status().envelope_nm, 8.0);
  EXPECT_DOUBLE_EQ(c.status().c_t, 1.0);
  e.crank_angle_rad = pi + 0.2;  // next half-turn: the previous one's peak still counts
  run(c, e, 20);
  EXPECT_DOUBLE_EQ(c.status().envelope_nm, 8.0);
  e.crank_angle_rad = 2.0 * pi + 0.2;  // a whole half-turn at 1.5 N·m
  c.step(e);
  EXPECT_DOUBLE_EQ(c.status().envelope_nm, 1.5);
  EXPECT_DOUBLE_EQ(c.status().c_t, 0.0);  // 1.5 N·m is below T_threshold
}

// GIVEN a held 8 N·m envelope WHEN the rider stops (envelope 0) within the same half-turn THEN the
// hold is dropped on the first tick the low-passed envelope (clipped at T_threshold, time constant
// stop_filter_tau_s) is at or below stop_torque_nm: k = ceil(ln(0.5 / 2) / ln(1 - dt / tau)) = 28
TEST_F(CadenceControllerTest, StopFilterDropsTheHold) {
  CadenceController c(p);
  Estimate e = at(5.0, 8.0);
  run(c, e, 200);
  e.cyclist_torque_nm = e.cyclist_offset_nm = 0.0;
  const double alpha = p.dt_s / p.stop_filter_tau_s;
  const int k = static_cast<int>(
      std::ceil(std::log(p.stop_torque_nm / p.torque_threshold_nm) / std::log(1.0 - alpha)));
  ASSERT_EQ(k, 28);
  run(c, e, k - 1);
  EXPECT_DOUBLE_EQ(c.status().envelope_nm, 8.0);
  c.step(e);
  EXPECT_DOUBLE_EQ(c.status().envelope_nm, 0.0);
  EXPECT_DOUBLE_EQ(c.status().c_t, 0.0);
}

// GIVEN a crank at rest WHEN the request jumps to omega_opt C_v(v_fix) THEN the target ramps at
// (dw/dt)max = omega_opt C_v(v_fix) / 2 s: half-way at 1 s, there at 2 s and not before
TEST_F(CadenceControllerTest, BuildUpTakesTwoSeconds) {
  CadenceController c(p);
  const Estimate e = at(p.v_fix_mps, 0.0);
  const double goal = p.omega_opt_rad_s * p.v_fix_mps / p.v_switch_mps;
  run(c, e, 1000);
  EXPECT_NEAR(c.status().crank_target_rad_s, 0.5 * goal, 1e-9);
  run(c, e, 990);
  EXPECT_LT(c.status().crank_target_rad_s, goal - 1e-4);
  run(c, e, 11);
  EXPECT_NEAR(c.status().crank_target_rad_s, goal, 1e-12);
}

// GIVEN the crank at omega_opt at speed WHEN the rider stops pushing THEN the target falls at
// omega_opt / 200 ms: half at 100 ms, zero at 200 ms (the mechanical freewheel's figure)
TEST_F(CadenceControllerTest, StopsWithin200ms) {
  CadenceController c(p);
  run(c, at(3.0, 20.0, p.omega_opt_rad_s), 6000);
  ASSERT_NEAR(c.status().crank_target_rad_s, p.omega_opt_rad_s, 1e-12);
  const Estimate stop = at(3.0, 0.0, p.omega_opt_rad_s);
  // The stop filter first takes k ticks to drop the envelope hold (StopFilterDropsTheHold):
  // the ramp starts on tick k.
  const int k = stop_detect_ticks(p.torque_threshold_nm, 0.0);
  run(c, stop, k - 1 + 100);
  EXPECT_NEAR(c.status().crank_target_rad_s, 0.5 * p.omega_opt_rad_s, 1e-9);
  run(c, stop, 101);
  EXPECT_NEAR(c.status().crank_target_rad_s, 0.0, 1e-12);
  // The crank then stands still: the MG1 target is the Willis speed of a still crank.
  const Command cmd = c.step(stop);
  EXPECT_NEAR(cmd.mg1_speed_target_rad_s, willis_mg1(stop.wheel_speed_rad_s, 0.0), 1e-9);
}

// GIVEN standstill WHEN estimate noise asks MG1 for less than 200 rpm THEN the target is exactly 0;
// GIVEN motion at 0.5 m/s WHEN the same small target results THEN it passes (dead zone only at rest)
TEST_F(CadenceControllerTest, DeadZoneOnlyAtStandstill) {
  CadenceController c(p);
  Estimate e = at(0.0, 2.0);
  e.wheel_speed_rad_s = 1.2;  // noisy wheel speed: Willis gives ~1.2 * 14.6 = 17.5 rad/s < 200 rpm
  ASSERT_LT(willis_mg1(e.wheel_speed_rad_s, 0.0), p.mg1_dead_zone_rad_s);
  const Command cmd = run(c, e, 50);
  EXPECT_EQ(cmd.mg1_speed_target_rad_s, 0.0);
  EXPECT_TRUE(c.status().dead_zone);

  CadenceController m(p);
  const Estimate moving = at(0.5, 20.0, 0.0);
  const Command cm = m.step(moving);
  EXPECT_FALSE(m.status().dead_zone);
  EXPECT_GT(std::fabs(cm.mg1_speed_target_rad_s), 0.0);
  EXPECT_LT(std::fabs(cm.mg1_speed_target_rad_s), p.mg1_dead_zone_rad_s);
}

// GIVEN a speed where 70 rpm would need MG1 beyond 95 % of its maximum WHEN stepping THEN the
// target saturates at exactly 95 % and the crank target is the (faster) one that MG1 speed gives
TEST_F(CadenceControllerTest, Mg1SaturatesAt95Percent) {
  CadenceController c(p);
  const double v = 12.0;
  const Estimate e = at(v, 0.0, p.omega_opt_rad_s);
  ASSERT_GT(willis_mg1(e.wheel_speed_rad_s, p.omega_opt_rad_s), mg1_sat());
  const Command cmd = run(c, e, 100);
  EXPECT_DOUBLE_EQ(cmd.mg1_speed_target_rad_s, mg1_sat());
  EXPECT_TRUE(c.status().saturated);
  EXPECT_NEAR(c.status().crank_target_rad_s, crank_from(e.wheel_speed_rad_s, mg1_sat()), 1e-9);
  EXPECT_GT(c.status().crank_target_rad_s, p.omega_opt_rad_s);
}

// GIVEN 5 m/s with MG1 near 176 rad/s WHEN the rider's torque on MG1 exceeds 95 % of MG1's limit
// there THEN the guard sets |MG1| to where that torque is 90 % of the limit (seed fig. 18)
TEST_F(CadenceControllerTest, StepThroughGuardSlowsMg1To90Percent) {
  CadenceController c(p);
  run(c, at(5.0, 10.0, p.omega_opt_rad_s), 6000);
  const double torque = 25.0;
  Estimate e = at(5.0, torque, p.omega_opt_rad_s);
  const double limit = detail::mg1_torque_limit_nm(p, e.mg1_speed_rad_s);
  ASSERT_GT(induced(torque), p.step_through_trip * limit);
  const Command cmd = c.step(e);
  EXPECT_TRUE(c.status().step_through);
  EXPECT_FALSE(c.status().step_through_fallback);
  const double w = std::fabs(cmd.mg1_speed_target_rad_s);
  EXPECT_LT(w, std::fabs(e.mg1_speed_rad_s));
  EXPECT_NEAR(induced(torque) / detail::mg1_torque_limit_nm(p, w), p.step_through_target, 1e-9);
  // Hysteresis: at the guarded speed the torque is 90 % of the limit; it stays engaged until
  // the unrestricted target itself is slow enough.
  e.mg1_speed_rad_s = cmd.mg1_speed_target_rad_s;
  c.step(e);
  EXPECT_TRUE(c.status().step_through);
  // A light push releases it: the target goes back to the Willis speed of the crank target.
  const Estimate light = at(5.0, 5.0, p.omega_opt_rad_s);
  c.step(light);
  EXPECT_FALSE(c.status().step_through);
}

// GIVEN a rider torque on MG1 beyond its stall torque WHEN stepping THEN the fallback lowers the
// MG1 target by 4000 rpm/s (4 rpm per 1 ms tick), which speeds the crank up
TEST_F(CadenceControllerTest, StepThroughFallbackRamps4000RpmPerSecond) {
  CadenceController c(p);
  const Estimate e = at(3.0, 100.0, p.omega_opt_rad_s);
  ASSERT_GT(induced(100.0) / p.step_through_target, p.mg1_stall_torque_nm);
  const Command a = c.step(e);
  const Command b = c.step(e);
  EXPECT_TRUE(c.status().step_through_fallback);
  EXPECT_NEAR(b.mg1_speed_target_rad_s - a.mg1_speed_target_rad_s, -4000.0 * kRpm * 1e-3, 1e-9);
  EXPECT_GT(c.status().crank_target_rad_s,
            crank_from(e.wheel_speed_rad_s, a.mg1_speed_target_rad_s));
  // The ramp stops at the saturation bound.
  const Command end = run(c, e, 3000);
  EXPECT_DOUBLE_EQ(end.mg1_speed_target_rad_s, -mg1_sat());
}

// GIVEN cruising at 3 m/s WHEN the rider pushes backwards THEN the pedals are brought to rest
// within 200 ms and held, and MG2 regenerates regen_factor * G * T_cyc (negative)
TEST_F(CadenceControllerTest, BackpedalHoldsPedalsAndRegenerates) {
  CadenceController c(p);
  run(c, at(3.0, 20.0, p.omega_opt_rad_s), 6000);
  const Estimate back = at(3.0, -8.0, p.omega_opt_rad_s);
  Command cmd = run(c, back, stop_detect_ticks(p.torque_threshold_nm, -8.0) - 1 + 201);
  EXPECT_NEAR(c.status().crank_target_rad_s, 0.0, 1e-12);
  EXPECT_TRUE(c.status().backpedal);
  EXPECT_NEAR(cmd.mg1_speed_target_rad_s, willis_mg1(back.wheel_speed_rad_s, 0.0), 1e-9);
  EXPECT_NEAR(cmd.mg2_torque_target_nm, -8.0 * wheel_gain() * p.regen_factor, 1e-9);
  // A harder push is bounded by MG2's torque.
  cmd = run(c, at(3.0, -20.0, 0.0), 10);
  ASSERT_FALSE(c.status().step_through);
  EXPECT_DOUBLE_EQ(cmd.mg2_torque_target_nm, -p.mg2_max_torque_nm);
  // Regeneration fades out near standstill so it never drives the bike backwards.
  CadenceController slow(p);
  cmd = slow.step(at(0.5, -8.0));
  EXPECT_NEAR(cmd.mg2_torque_target_nm,
              -8.0 * wheel_gain() * p.regen_factor * 0.5 / p.regen_fade_speed_mps, 1e-9);
}

// GIVEN standstill WHEN a foot rests on the pedal (10 N·m) THEN MG1 is held at exactly 0 and
// MG2 cancels the rider's drive on the wheel, G * T_cyc (Q_carrier of drivetrain.hpp)
TEST_F(CadenceControllerTest, StandstillCrankHold) {
  p.hold_torque_max_nm = 25.0;  // enabled (off by default: needs a trustworthy torque)
  CadenceController c(p);
  const Command cmd = run(c, at(0.0, 10.0), 500);
  EXPECT_EQ(cmd.mg1_speed_target_rad_s, 0.0);
  EXPECT_TRUE(c.status().crank_hold);
  EXPECT_NEAR(cmd.mg2_torque_target_nm, -10.0 * wheel_gain(), 1e-9);
  const auto q = generalised_forces(d, DriveTorques{0.0, 10.0, cmd.mg2_torque_target_nm, 0.0});
  EXPECT_NEAR(q[1], 0.0, 1e-9);
  // Above the hold threshold the rider starts: no hold, forward support.
  c.step(at(0.0, p.hold_torque_max_nm + 5.0));
  EXPECT_FALSE(c.status().crank_hold);
  // A backward push at rest is no resting foot: no hold, and no regeneration at zero speed.
  const Command back = c.step(at(0.0, -10.0));
  EXPECT_FALSE(c.status().crank_hold);
  EXPECT_EQ(back.mg2_torque_target_nm, 0.0);
}

// GIVEN Snare's linear decay model WHEN f_s(v) is built THEN a_desired = c1 - c2 v, and at every
// table node (1 + f_s) G T_cyc,max / r_w = m_eq a_desired where f_s is not clamped
TEST_F(CadenceControllerTest, SupportFactorFromLinearDecayModel) {
  EXPECT_DOUBLE_EQ(detail::desired_acceleration_mps2(p, 0.0), p.accel_c1_mps2);
  EXPECT_NEAR(detail::desired_acceleration_mps2(p, 10.0), p.accel_c1_mps2 - 10.0 * p.accel_c2_per_s,
              1e-12);
  EXPECT_DOUBLE_EQ(detail::desired_acceleration_mps2(p, 1000.0), 0.0);
  CadenceController c(p);
  const double m_eq = carrier_inertia_kgm2(d) / (d.wheel_radius_m * d.wheel_radius_m);
  int unclamped = 0;
  for (std::size_t i = 0; i < kSupportNodes; ++i) {
    const double v = static_cast<double>(i) * p.support_step_mps;
    const double fs = c.support_table()[i];
    EXPECT_GE(fs, 0.0);
    EXPECT_LE(fs, p.support_max);
    if (fs <= 0.0 || fs >= p.support_max) continue;
    ++unclamped;
    const double w1 = detail::steady_mg1_speed_rad_s(p, v);
    const double t_cyc_max = p.step_through_target * detail::mg1_torque_limit_nm(p, w1) /
                             (d.k_mg1_sun * d.rho / d.k_ring_crank);
    EXPECT_NEAR((1.0 + fs) * wheel_gain() * t_cyc_max / d.wheel_radius_m,
                m_eq * detail::desired_acceleration_mps2(p, v), 1e-9)
        << v;
  }
  EXPECT_GT(unclamped, 5);
  // Interpolation between nodes is linear.
  const double mid = c.support_factor(4.5 * p.support_step_mps);
  EXPECT_NEAR(mid, 0.5 * (c.support_table()[5] + c.support_table()[4]), 1e-12);
}

// GIVEN the prototype's numbers WHEN the support table is built THEN a few nodes match f_s worked
// out by hand from seed 002 sec. 3.3.4 (Willis-consistent G, seed-notes), not with the law's
// helpers. Common: m_eq = (0.25 + 100 x 0.35^2) / 0.35^2 = 102.0408 kg; G = 1.34 / (21/52) =
// 3.31810; k = 0.27 x 0.34 / (21/52) = 0.227314; crank = omega_opt = 7.330383 rad/s (C_v = 1).
//  4 m/s: w = 11.428571; MG1 = (1.34 w - 0.403846 x 7.330383) / 0.0918 = 12.353939 / 0.0918
//         = 134.5745 rad/s; T_lim = min(12 (1 - 134.5745 / 418.879) = 8.1447, 750 / 134.5745 =
//         5.5731) = 5.5731; T_cyc,max = 0.9 x 5.5731 / 0.227314 = 22.0655; a = 3 - 0.4 = 2.6;
//         f_s = 102.0408 x 2.6 x 0.35 / (3.31810 x 22.0655) - 1 = 92.857 / 73.215 - 1 = 0.2683.
//  6 m/s: MG1 = (22.971429 - 2.960347) / 0.0918 = 217.9856; T_lim = min(5.7552, 3.4406) =
//         3.4406; T_cyc,max = 13.6223; a = 2.4; f_s = 85.714 / 45.199 - 1 = 0.8963.
//  9 m/s: MG1 = 31.496796 / 0.0918 = 343.1024; T_lim = min(12 (1 - 0.819096) = 2.1708,
//         2.1859) = 2.1708 (the linear branch binds); T_cyc,max = 8.5950; a = 2.1;
//         f_s = 75.0 / 28.519 - 1 = 1.6298.
// 10 m/s: MG1 = 384.808; T_lim = 0.97607; T_cyc,max = 3.8645; f_s = 71.429 / 12.823 - 1 = 4.57
//         -> clamped to support_max = 4.  0 m/s: T_lim = 12 (stall), f_s = 107.14 / 157.65 - 1 < 0
//         -> 0. Tolerance 1e-3: the hand arithmetic carries 5-6 significant digits.
TEST_F(CadenceControllerTest, SupportTableNodesPinnedByHand) {
  CadenceController c(p);
  ASSERT_DOUBLE_EQ(p.support_step_mps, 0.5);
  const auto& t = c.support_table();
  EXPECT_DOUBLE_EQ(t[0], 0.0);
  EXPECT_NEAR(t[8], 0.2683, 1e-3);
  EXPECT_NEAR(t[12], 0.8963, 1e-3);
  EXPECT_NEAR(t[18], 1.6298, 1e-3);
  EXPECT_DOUBLE_EQ(t[20], 4.0);
}

// GIVEN the support factor of the current speed WHEN the rider pedals forward THEN MG2 =
// f_s(v) G T_cyc; with f_s^d set, a torque step adds f_s^d dT/dt, decaying with tau
TEST_F(CadenceControllerTest, Mg2SupportAndDifferentialTerm) {
  CadenceController c(p);
  const double v = 7.0;
  const Command cmd = run(c, at(v, 6.0, p.omega_opt_rad_s), 2000);
  EXPECT_NEAR(cmd.mg2_torque_target_nm, c.support_factor(v) * wheel_gain() * 6.0, 1e-9);

  CadenceControlParams pd = p;
  pd.diff_support_s = 0.05;
  CadenceController dc(pd);
  run(dc, at(v, 6.0, p.omega_opt_rad_s), 2000);  // filter settled on 6 N·m
  const Command step = dc.step(at(v, 9.0, p.omega_opt_rad_s));
  // First-order filter: T_f = 6 + (dt / tau) (9 - 6); dT/dt = (9 - T_f) / tau.
  const double tf = 6.0 + pd.dt_s / pd.torque_rate_tau_s * 3.0;
  const double rate = (9.0 - tf) / pd.torque_rate_tau_s;
  EXPECT_NEAR(dc.status().torque_rate_nm_s, rate, 1e-9);
  EXPECT_NEAR(step.mg2_torque_target_nm,
              dc.support_factor(v) * wheel_gain() * 9.0 + pd.diff_support_s * rate, 1e-9);
  // One time constant later the rate estimate has decayed by (1 - dt/tau)^50 ~ e^-1.
  run(dc, at(v, 9.0, p.omega_opt_rad_s), 50);
  EXPECT_NEAR(dc.status().torque_rate_nm_s,
              rate * std::pow(1.0 - pd.dt_s / pd.torque_rate_tau_s, 50.0), 1e-9);
}

// GIVEN the MG2-less variant (roller stand, seed 002 sec. 4.3) WHEN pedalling, holding or
// backpedalling THEN MG2 is always commanded 0
TEST_F(CadenceControllerTest, NoMg2VariantNeverCommandsMg2) {
  CadenceControlParams q = p;
  q.drivetrain.mg2_fitted = false;
  CadenceController c(q);
  for (const Estimate& e : {at(0.0, 10.0), at(5.0, 30.0, 7.0), at(6.0, -20.0, 0.0)}) {
    EXPECT_EQ(c.step(e).mg2_torque_target_nm, 0.0);
  }
}

// GIVEN NaN, +-inf, huge values or valid == false in any field WHEN stepping THEN the command is
// finite, within the MG1 / MG2 bounds, the previous MG1 target is held and MG2 is 0
TEST_F(CadenceControllerTest, NonFiniteAndHugeInputsGiveBoundedHold) {
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity(),
                        1e300,
                        -1e300,
                        1e6};
  for (int field = 0; field < 7; ++field) {
    for (const double x : bad) {
      CadenceController c(p);
      const Command good = run(c, at(3.0, 20.0, p.omega_opt_rad_s), 300);
      Estimate e = at(3.0, 20.0, p.omega_opt_rad_s);
      double* f[] = {&e.bike_speed_mps,  &e.wheel_speed_rad_s, &e.crank_speed_rad_s,
                     &e.mg1_speed_rad_s, &e.cyclist_torque_nm, &e.cyclist_offset_nm,
                     &e.cyclist_max_nm};
      *f[field] = x;
      const Command cmd = c.step(e);
      EXPECT_TRUE(c.status().input_fault) << field << " " << x;
      EXPECT_EQ(cmd.mg1_speed_target_rad_s, good.mg1_speed_target_rad_s);
      EXPECT_EQ(cmd.mg2_torque_target_nm, 0.0);
      // Recovery on the next good Estimate.
      c.step(at(3.0, 20.0, p.omega_opt_rad_s));
      EXPECT_FALSE(c.status().input_fault);
    }
  }
  CadenceController c(p);
  Estimate invalid = at(5.0, 20.0, 7.0);
  invalid.valid = false;
  EXPECT_EQ(c.step(invalid).mg2_torque_target_nm, 0.0);
  EXPECT_TRUE(c.status().input_fault);
}

// GIVEN 200,000 random Estimates (log-uniform magnitudes up to 1e9, random signs, modes, NaN)
// WHEN stepping one controller through them THEN every command is finite and bounded
TEST_F(CadenceControllerTest, RandomInputsAlwaysBounded) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> expo(-3.0, 9.0);
  std::uniform_int_distribution<int> coin(0, 15);
  auto value = [&]() {
    const int k = coin(rng);
    if (k == 0) return std::numeric_limits<double>::quiet_NaN();
    const double m = k < 8 ? std::pow(10.0, expo(rng) * 0.25) : std::pow(10.0, expo(rng));
    return (k % 2 == 0) ? -m : m;
  };
  CadenceController c(p);
  for (int i = 0; i < 200000; ++i) {
    Estimate e{};
    e.valid = coin(rng) != 0;
    e.mode = static_cast<EstimatorMode>(coin(rng) % 3);
    e.bike_speed_mps = value();
    e.wheel_speed_rad_s = coin(rng) < 12 ? e.bike_speed_mps / d.wheel_radius_m : value();
    e.crank_speed_rad_s = value();
    e.mg1_speed_rad_s = value();
    e.cyclist_torque_nm = value();
    e.cyclist_offset_nm = value();
    e.cyclist_max_nm = value();
    const Command cmd = c.step(e);
    ASSERT_TRUE(std::isfinite(cmd.mg1_speed_target_rad_s)) << i;
    ASSERT_TRUE(std::isfinite(cmd.mg2_torque_target_nm)) << i;
    ASSERT_LE(std::fabs(cmd.mg1_speed_target_rad_s), mg1_sat()) << i;
    ASSERT_LE(std::fabs(cmd.mg2_torque_target_nm), p.mg2_max_torque_nm) << i;
    ASSERT_TRUE(std::isfinite(c.status().crank_target_rad_s)) << i;
  }
}

// GIVEN a controller engaged at speed WHEN reset from the Estimate THEN the first target is the
// Willis speed of the estimated crank speed (no jump), and reset() returns to rest
TEST_F(CadenceControllerTest, ResetFromEstimateIsBumpless) {
  CadenceController c(p);
  const Estimate e = at(3.0, 20.0, p.omega_opt_rad_s);
  c.reset(e);
  const Command cmd = c.step(e);
  EXPECT_NEAR(cmd.mg1_speed_target_rad_s, e.mg1_speed_rad_s, 1e-9);
  c.reset();
  EXPECT_EQ(c.status().crank_target_rad_s, 0.0);
  EXPECT_EQ(c.step(at(0.0, 0.0)).mg1_speed_target_rad_s, 0.0);
}

TEST_F(CadenceControllerTest, StopFilterGainIsClampedToOne) {
  // GIVEN stop-filter time constants above, at, below dt and degenerate ones WHEN the gain is derived THEN it is dt / tau above dt and exactly 1 otherwise (never > 1: the filter would overshoot or diverge)
  CadenceControlParams q;
  q.dt_s = 1.0e-3;
  q.stop_filter_tau_s = 0.02;
  EXPECT_DOUBLE_EQ(detail::stop_filter_alpha(q), 0.05);
  for (const double tau : {1.0e-3, 2.5e-4, 0.0, -0.02, std::numeric_limits<double>::quiet_NaN()}) {
    q.stop_filter_tau_s = tau;
    EXPECT_EQ(detail::stop_filter_alpha(q), 1.0) << tau;
  }
}

}  // namespace
}  // namespace ebike::cvt
