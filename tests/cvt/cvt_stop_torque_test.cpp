// The safe stop torque's lower bound (ebike/cvt/limiter.hpp crank_stop_time_s, derivation in
// docs/cvt-control.md "The stop torque's lower bound"): with the crank turning at the design's
// highest cadence (130 rpm), no rider torque and MG1 at its stop torque T, the Lagrange model of
// docs/cvt-model.md sec. 2 stops the crank after
//   t(T) = w_crank K_ms K_rc det M / (rho J_c T)
// and the limiter refuses a stop torque with t(T) > safe_stop_time_s. Expected values are computed
// here from the drivetrain's physical constants (inertias, ratios, mass), not from the function,
// and the bound is checked once against the simulator's plant. The bound is a NECESSARY
// condition: below it no stop in time is possible; above it the stop still depends on the safe
// target's ramp (docs/cvt-control.md "The stop torque's lower bound").
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <cstdio>

#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/limiter.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/fixed/host/cvt_limiter_convert.hpp"

namespace ebike::cvt {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRestRadS = 5.0 * 2.0 * kPi / 60.0;  // "stopped": below 5 rpm

class CvtStopTorqueTest : public ::testing::Test {
 protected:
  CvtLimiterParams p{};
  const DrivetrainParams& d = p.drivetrain;

  // The closed form, written out from the bodies' inertias (docs/cvt-control.md): the crank's
  // deceleration under an MG1 torque T with the carrier free is rho J_c T / (K_ms K_rc det M).
  double derived_stop_time_s(double torque_nm) const {
    const double c = d.j_crank_kgm2 / (d.k_ring_crank * d.k_ring_crank);  // crank at the ring
    const double j_c = d.j_wheels_kgm2 + d.mass_kg * d.wheel_radius_m * d.wheel_radius_m;
    const double m11 = d.j_mg1_kgm2 / (d.k_mg1_sun * d.k_mg1_sun) + c * d.rho * d.rho;
    const double m12 = -c * d.rho * (1.0 + d.rho);
    const double m22 = j_c + c * (1.0 + d.rho) * (1.0 + d.rho);
    const double det = m11 * m22 - m12 * m12;
    const double cadence = 130.0 * 2.0 * kPi / 60.0;
    return cadence * d.k_mg1_sun * d.k_ring_crank * det / (d.rho * j_c * torque_nm);
  }
  // The least stop torque the window allows (t is inversely proportional to T).
  double least_torque_nm() const { return derived_stop_time_s(1.0) / p.safe_stop_time_s; }
};

// GIVEN the seed 002 drivetrain WHEN the limiter's crank_stop_time_s is evaluated at 1, 2.5, 3 and
// 12 N·m THEN it equals the closed form computed from the inertias (1e-12 relative: the same
// arithmetic in another order), and against the docs' J_eff Delta_w / T (J_eff = J_MG1 + J_crank
// (rho K_ms / K_rc)^2 = K_ms^2 M11, Delta_w = K_rc w_crank / (rho K_ms)) it is longer by exactly
// the finite carrier's share, t / t_rigid - 1 = det M / (J_c M11) - 1 = c (1 + rho)^2 (J_MG1 /
// K_ms^2) / (J_c M11) (0.65 % for the seed 002 bike; 1e-9: the two ratios' rounding)
TEST_F(CvtStopTorqueTest, StopTimeIsTheDerivedClosedForm) {
  const double c = d.j_crank_kgm2 / (d.k_ring_crank * d.k_ring_crank);
  const double j_c = d.j_wheels_kgm2 + d.mass_kg * d.wheel_radius_m * d.wheel_radius_m;
  const double m11 = d.j_mg1_kgm2 / (d.k_mg1_sun * d.k_mg1_sun) + c * d.rho * d.rho;
  const double share = c * (1.0 + d.rho) * (1.0 + d.rho) *
                       (d.j_mg1_kgm2 / (d.k_mg1_sun * d.k_mg1_sun)) / (j_c * m11);
  ASSERT_GT(share, 0.0);
  ASSERT_LT(share, 0.01) << "the carrier's share is small: the J_eff picture holds";
  for (const double t_nm : {1.0, 2.5, 3.0, 12.0}) {
    const double t = crank_stop_time_s(d, t_nm, kSafeStopCadenceRadS);
    EXPECT_NEAR(t, derived_stop_time_s(t_nm), 1e-12 * t) << t_nm;
    const double ratio = d.rho * d.k_mg1_sun / d.k_ring_crank;
    const double j_eff = d.j_mg1_kgm2 + d.j_crank_kgm2 * ratio * ratio;
    const double rigid = j_eff * (kSafeStopCadenceRadS / ratio) / t_nm;
    EXPECT_NEAR(t / rigid - 1.0, share, 1e-9) << t_nm;
  }
  EXPECT_TRUE(std::isinf(crank_stop_time_s(d, 0.0, kSafeStopCadenceRadS)));
  EXPECT_TRUE(std::isinf(crank_stop_time_s(d, -1.0, kSafeStopCadenceRadS)));
  EXPECT_NEAR(least_stop_torque_nm(d, 0.2), least_torque_nm(), 1e-12 * least_torque_nm());
}

// GIVEN the shipped defaults (3 N·m, 200 ms) WHEN built THEN accepted, with the derived stop
// time inside the window; GIVEN the stop torque 0.1 % below the derived least torque (2.46 N·m)
// THEN both cores refuse the set (bad config: MG1 free), and 0.1 % above it THEN both accept it
TEST_F(CvtStopTorqueTest, LimiterRefusesAStopTorqueThatCannotStopInTime) {
  EXPECT_FALSE(CvtLimiter(p).latched());
  EXPECT_LE(derived_stop_time_s(p.mg1_safe_stop_torque_nm), p.safe_stop_time_s);
  CvtLimiterParams below = p;
  below.mg1_safe_stop_torque_nm = least_torque_nm() * 0.999;
  CvtLimiter l(below);
  EXPECT_TRUE(l.latched());
  EXPECT_NE(l.status().fault_bits & kCvtLimBadConfig, 0u);
  EXPECT_EQ(l.output().mg1_torque_limit_nm, 0.0);
  EXPECT_FALSE(fixed::host::to_fixed(below).config_ok);
  CvtLimiterParams above = p;
  above.mg1_safe_stop_torque_nm = least_torque_nm() * 1.001;
  EXPECT_FALSE(CvtLimiter(above).latched());
  EXPECT_TRUE(fixed::host::to_fixed(above).config_ok);
  // A longer window allows a smaller torque: the same rule, scaled.
  CvtLimiterParams slow = below;
  slow.safe_stop_time_s = 0.25;
  EXPECT_FALSE(CvtLimiter(slow).latched());
}

// GIVEN a cap below the least torque (mg1_max_torque_nm = 2 N·m) with the default 3 N·m stop
// torque WHEN built THEN refused: the torque applied in the window is min(3, 2) = 2 N·m, which
// needs 246 ms > 200 ms (the old check, at 3 N·m, let it through); a cap just above the least
// THEN accepted. GIVEN a 50 ms tick and safe_stop_time_s = 70 ms (one whole tick: a 50 ms
// window) with 8 N·m, which stops in 61 ms THEN refused (the old check compared 61 ms with 70
// ms), and 1.001 x the least for the 50 ms window THEN accepted. Both cores
TEST_F(CvtStopTorqueTest, TheBoundUsesTheClippedTorqueAndTheWholeTickWindow) {
  CvtLimiterParams low_cap = p;
  low_cap.mg1_max_torque_nm = 2.0;
  ASSERT_GT(derived_stop_time_s(2.0), p.safe_stop_time_s);
  ASSERT_LE(derived_stop_time_s(p.mg1_safe_stop_torque_nm), p.safe_stop_time_s);
  EXPECT_TRUE(CvtLimiter(low_cap).latched());
  EXPECT_FALSE(fixed::host::to_fixed(low_cap).config_ok);
  low_cap.mg1_max_torque_nm = least_torque_nm() * 1.001;
  EXPECT_FALSE(CvtLimiter(low_cap).latched());
  EXPECT_TRUE(fixed::host::to_fixed(low_cap).config_ok);

  CvtLimiterParams coarse = p;
  coarse.dt_s = 0.05;
  coarse.safe_stop_time_s = 0.07;  // llround(1.4) = 1 tick
  coarse.mg1_safe_stop_torque_nm = 8.0;
  ASSERT_LT(derived_stop_time_s(8.0), 0.07);
  ASSERT_GT(derived_stop_time_s(8.0), 0.05);
  EXPECT_EQ(stop_window_s(coarse.safe_stop_time_s, coarse.dt_s), 0.05);
  EXPECT_TRUE(CvtLimiter(coarse).latched());
  EXPECT_FALSE(fixed::host::to_fixed(coarse).config_ok);
  coarse.mg1_safe_stop_torque_nm = derived_stop_time_s(1.0) / 0.05 * 1.001;
  EXPECT_FALSE(CvtLimiter(coarse).latched()) << "the rule, not another one, refused it";
  EXPECT_TRUE(fixed::host::to_fixed(coarse).config_ok);
}

// GIVEN the simulator's plant cruising at 20 km/h with MG1 holding the crank at 130 rpm, the rider
// coasting (legs on the pedals, no push) WHEN safe mode is forced with the stop torque at the
// derived least value (+0.1 %) THEN the crank is below 5 rpm for good within [0.8, 1.0] of the
// derived time t. Why these bounds: the derivation leaves out what only helps (the legs' 0.2
// N·m·s damping, about 10 % of the stop torque referred to MG1; the road load slowing the
// carrier, ~3 %; "stopped" is 5 rpm, 4 % of 130: together ~17 %, so >= 0.8 t) and what only
// hurts by a few ms (MG1's PI saturating one tick after the safe target starts moving, its
// linear tail below T / Kp, the chain's 2° freeplay), which the helping terms outweigh here
// because the target starts from the speed MG1 tracks (no ramp: that case is the docs' table)
TEST_F(CvtStopTorqueTest, SimulatorStopsTheCrankWithinTheDerivedTimeAtTheLeastTorque) {
  CvtLimiterParams lp = p;
  lp.mg1_safe_stop_torque_nm = least_torque_nm() * 1.001;
  ASSERT_FALSE(CvtLimiter(lp).latched());
  const double t_derived = derived_stop_time_s(lp.mg1_safe_stop_torque_nm);
  const double crank_rad_s = 130.0 * 2.0 * kPi / 60.0;
  Scenario s;
  s.duration_s = 1.0;
  s.initial.speed_mps = 20.0 / 3.6;
  s.initial.crank_rad_s = crank_rad_s;
  RiderSegment coast;
  coast.action = RiderAction::kCoast;
  coast.transition_s = 0.0;
  s.program.then(coast);
  Simulator sim(s);
  CvtLimiter lim(lp);
  const std::size_t safe_from = 300;  // 0.3 s of cruise: MG1 on the 130 rpm target
  std::size_t last_moving = safe_from;
  Truth t = sim.truth();
  for (std::size_t i = 0; i < 700; ++i) {
    CvtLimiterInput in{};
    in.estimate.valid = true;
    in.estimate.bike_speed_mps = t.bike_speed_mps;
    in.estimate.wheel_speed_rad_s = t.wheel_speed_rad_s;
    in.assist_level = 0;  // no MG2
    in.force_safe = i >= safe_from;
    // Willis: the MG1 speed that turns the crank at 130 rpm at this wheel speed.
    in.command.mg1_speed_target_rad_s =
        ((1.0 + d.rho) * t.wheel_speed_rad_s - d.k_ring_crank * crank_rad_s) /
        (d.rho * d.k_mg1_sun);
    t = sim.step(lim.step(in)).truth;
    if (i + 1 == safe_from) {
      ASSERT_NEAR(t.crank_speed_rad_s, crank_rad_s, 0.05 * crank_rad_s) << "cruise at 130 rpm";
    }
    if (i >= safe_from && std::fabs(t.crank_speed_rad_s) >= kRestRadS) last_moving = i + 1;
  }
  const double stop_s = static_cast<double>(last_moving - safe_from) * s.dt_s;
  std::printf("[ stop torque ] least %.4f N·m: derived %.1f ms, plant %.1f ms\n",
              lp.mg1_safe_stop_torque_nm, t_derived * 1e3, stop_s * 1e3);
  EXPECT_LE(stop_s, t_derived);
  EXPECT_GE(stop_s, 0.8 * t_derived);
}

}  // namespace
}  // namespace ebike::cvt
