// Unit tests of the fixed-point CVT cadence / support law (ebike/fixed/cvt/control.hpp) and its
// equivalence with the float reference (ebike/cvt/control.hpp) on a synthetic Estimate stream,
// with a per-tick error bound propagated from the Q formats (derivation: docs/cvt-control.md).
#include "ebike/fixed/cvt/control.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "cvt_recorded_ride.hpp"
#include "ebike/cvt/control.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"

namespace ebike::fixed::cvt {
namespace {

namespace fc = ebike::cvt;

// Half an LSB of each format, in its unit.
constexpr double kHalf8 = 0x1p-24;   // Q8_23
constexpr double kHalf12 = 0x1p-20;  // Q12_19
constexpr double kHalf5 = 0x1p-27;   // Q5_26
constexpr double kHalf6 = 0x1p-26;   // Q6_25
constexpr double kHalf0 = 0x1p-32;   // Q0_31
constexpr double kHalf1 = 0x1p-31;   // Q1_30
constexpr double kHalf16 = 0x1p-16;  // Q16_15

// The crank hold is off by default (control.hpp); enabled here so that its branch is compared.
fc::CadenceControlParams hold_enabled() {
  fc::CadenceControlParams p{};
  p.hold_torque_max_nm = 25.0;
  return p;
}

class CadenceControllerFixedTest : public ::testing::Test {
 protected:
  fc::CadenceControlParams fp = hold_enabled();
  CadenceControlParams q = host::to_fixed(fp);

  fc::Estimate at(double v, double torque, double crank) const {
    const fc::DrivetrainParams& d = fp.drivetrain;
    fc::Estimate e{};
    e.valid = true;
    e.mode = std::fabs(v) < 0.05 ? fc::EstimatorMode::kStandstill : fc::EstimatorMode::kSine;
    e.bike_speed_mps = v;
    e.wheel_speed_rad_s = v / d.wheel_radius_m;
    e.crank_speed_rad_s = crank;
    e.mg1_speed_rad_s =
        ((1.0 + d.rho) * e.wheel_speed_rad_s - d.k_ring_crank * crank) / (d.rho * d.k_mg1_sun);
    e.cyclist_torque_nm = torque;
    e.cyclist_offset_nm = torque;
    return e;
  }
  static Command run(CadenceController& c, const Estimate& e, int n) {
    Command out{};
    for (int i = 0; i < n; ++i) out = c.step(e);
    return out;
  }
};

// GIVEN the fixed law WHEN the request steps to omega_opt C_v(v_fix) THEN the quantised ramp
// reaches it after ceil(goal / step) ticks, i.e. 2 s to within one tick, and stops exactly there
TEST_F(CadenceControllerFixedTest, BuildUpTakesTwoSeconds) {
  CadenceController c(q);
  const Estimate e = host::to_fixed(at(fp.v_fix_mps, 0.0, 0.0));
  const Command first = c.step(e);
  (void)first;
  const CrankState goal = q_cast<CrankState>(c.status().crank_request_rad_s);
  const auto ticks = (goal.raw() + q.rise_step.raw() - 1) / q.rise_step.raw();
  EXPECT_NEAR(static_cast<double>(ticks), 2000.0, 1.0);
  run(c, e, static_cast<int>(ticks) - 2);
  EXPECT_LT(c.status().crank_target_rad_s, goal);
  run(c, e, 1);
  EXPECT_EQ(c.status().crank_target_rad_s, goal);
  run(c, e, 100);
  EXPECT_EQ(c.status().crank_target_rad_s, goal);
}

// GIVEN 70 rpm at 3 m/s WHEN the rider stops THEN the hold drops after 28 ticks and the fixed
// target is 0 200 (+1) ticks later
TEST_F(CadenceControllerFixedTest, StopsWithin200ms) {
  CadenceController c(q);
  run(c, host::to_fixed(at(3.0, 20.0, fp.omega_opt_rad_s)), 6000);
  ASSERT_NEAR(c.status().crank_target_rad_s.to_double(), fp.omega_opt_rad_s, 1e-6);
  const Estimate stop = host::to_fixed(at(3.0, 0.0, fp.omega_opt_rad_s));
  // First the stop filter drops the envelope hold: ceil(ln(0.5 / 2) / ln(0.95)) = 28 ticks
  // (0.95^27 = 0.2503 and 0.95^28 = 0.238 are far from the 0.25 boundary compared with the
  // Q1_30 / Q8_23 rounding, so the fixed filter decides on the same tick).
  run(c, stop, 27);
  EXPECT_EQ(c.status().envelope_nm, Torque{20.0});
  run(c, stop, 1);
  EXPECT_EQ(c.status().envelope_nm, Torque{});
  run(c, stop, 198);
  EXPECT_GT(c.status().crank_target_rad_s, CrankState{});
  run(c, stop, 2);
  EXPECT_EQ(c.status().crank_target_rad_s, CrankState{});
}

// GIVEN standstill WHEN the raw MG1 target is below 200 rpm THEN the fixed output is exactly zero
TEST_F(CadenceControllerFixedTest, DeadZoneGivesExactZero) {
  CadenceController c(q);
  fc::Estimate e = at(0.0, 2.0, 0.0);
  e.wheel_speed_rad_s = 1.2;
  const Command cmd = run(c, host::to_fixed(e), 20);
  EXPECT_EQ(cmd.mg1_speed_target_rad_s.raw(), 0);
  EXPECT_TRUE(c.status().dead_zone);
}

// GIVEN 12 m/s and no torque WHEN stepping THEN the MG1 target is exactly the quantised 95 % bound
TEST_F(CadenceControllerFixedTest, SaturatesAtQuantised95Percent) {
  CadenceController c(q);
  const Command cmd = run(c, host::to_fixed(at(12.0, 0.0, fp.omega_opt_rad_s)), 50);
  EXPECT_EQ(cmd.mg1_speed_target_rad_s, q.mg1_target_max_rad_s);
  EXPECT_NEAR(cmd.mg1_speed_target_rad_s.to_double(),
              fp.mg1_speed_saturation * fp.mg1_max_speed_rad_s, kHalf12);
  EXPECT_TRUE(c.status().saturated);
}

// GIVEN a rider torque beyond MG1's stall torque WHEN stepping THEN each tick lowers the target
// by the quantised 4000 rpm/s * 1 ms step
TEST_F(CadenceControllerFixedTest, FallbackStep) {
  CadenceController c(q);
  const Estimate e = host::to_fixed(at(3.0, 100.0, fp.omega_opt_rad_s));
  const Command a = c.step(e);
  const Command b = c.step(e);
  EXPECT_TRUE(c.status().step_through_fallback);
  EXPECT_EQ((a.mg1_speed_target_rad_s - b.mg1_speed_target_rad_s), q.fallback_step);
  EXPECT_NEAR(q.fallback_step.to_double(), 4000.0 * 2.0 * 3.14159265358979323846 / 60.0 * 1e-3,
              kHalf12);
}

// GIVEN NaN / inf / huge in any field (through from_measurement, as the daemon converts) WHEN
// stepping THEN the fixed law faults: MG1 target held, MG2 zero, and recovers on good input
TEST_F(CadenceControllerFixedTest, NonFiniteInputsHold) {
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity(), 1e300, -1e6};
  for (int field = 0; field < 7; ++field) {
    for (const double x : bad) {
      CadenceController c(q);
      const Command good = run(c, host::to_fixed(at(3.0, 20.0, fp.omega_opt_rad_s)), 300);
      fc::Estimate e = at(3.0, 20.0, fp.omega_opt_rad_s);
      double* f[] = {&e.bike_speed_mps,  &e.wheel_speed_rad_s, &e.crank_speed_rad_s,
                     &e.mg1_speed_rad_s, &e.cyclist_torque_nm, &e.cyclist_offset_nm,
                     &e.cyclist_max_nm};
      *f[field] = x;
      const Command cmd = c.step(host::to_fixed(e));
      EXPECT_TRUE(c.status().input_fault) << field << " " << x;
      EXPECT_EQ(cmd.mg1_speed_target_rad_s, good.mg1_speed_target_rad_s);
      EXPECT_EQ(cmd.mg2_torque_target_nm.raw(), 0);
      c.step(host::to_fixed(at(3.0, 20.0, fp.omega_opt_rad_s)));
      EXPECT_FALSE(c.status().input_fault);
    }
  }
}

// GIVEN 200,000 Estimates of random raw words (every format's full range) WHEN stepping THEN
// every command is within the MG1 and MG2 bounds
TEST_F(CadenceControllerFixedTest, RandomRawWordsAlwaysBounded) {
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<std::int32_t> word(-0x7fffffff, 0x7fffffff);
  std::uniform_int_distribution<int> shift(0, 31);
  auto raw = [&]() { return std::int64_t{word(rng)} >> shift(rng); };
  CadenceController c(q);
  for (int i = 0; i < 200000; ++i) {
    Estimate e{};
    e.valid = (i % 17) != 0;
    e.mode = static_cast<EstimatorMode>(i % 3);
    e.bike_speed_mps = BikeSpeed::from_raw(raw());
    e.wheel_speed_rad_s = ShaftSpeed::from_raw(raw());
    e.crank_speed_rad_s = ShaftSpeed::from_raw(raw());
    e.mg1_speed_rad_s = MotorSpeed::from_raw(raw());
    e.cyclist_torque_nm = Torque::from_raw(raw());
    e.cyclist_offset_nm = Torque::from_raw(raw());
    e.cyclist_max_nm = Torque::from_raw(raw());
    const Command cmd = c.step(e);
    ASSERT_LE(abs(cmd.mg1_speed_target_rad_s), q.mg1_target_max_rad_s) << i;
    ASSERT_LE(abs(cmd.mg2_torque_target_nm), q.mg2_max_torque_nm) << i;
  }
}

// A synthetic 20 s Estimate stream through every branch of the law: standstill with a resting
// foot, start and ride up to 6 m/s with a Deruyter-shaped stroke, a push beyond the stall torque,
// sudden stop, backpedalling, MG1 saturation at 11 m/s, then noise with NaN ticks.
fc::Estimate synthetic(int tick, std::mt19937_64& rng, const fc::CadenceControlParams& p) {
  const fc::DrivetrainParams& d = p.drivetrain;
  std::normal_distribution<double> noise(0.0, 1.0);
  const double t = tick * 1e-3;
  double v = 0.0, offset = 0.0, amp = 0.0;
  fc::EstimatorMode mode = fc::EstimatorMode::kSine;
  if (t < 2.0) {
    v = 0.01 * noise(rng);
    offset = 8.0 + 0.5 * noise(rng);
    mode = fc::EstimatorMode::kStandstill;
  } else if (t < 10.0) {
    v = std::min(6.0, 0.8 * (t - 2.0));
    offset = 5.0;
    amp = 20.0;
  } else if (t < 10.3) {
    v = 6.0;
    offset = 60.0;
    amp = 20.0;
  } else if (t < 12.0) {
    v = 6.0;
    offset = 5.0;
    amp = 10.0;
  } else if (t < 14.0) {
    v = 6.0 - 0.1 * (t - 12.0);
  } else if (t < 16.0) {
    v = 5.8 - 0.9 * (t - 14.0);
    offset = -10.0;
  } else if (t < 18.0) {
    v = 4.0 + 3.5 * (t - 16.0);
    offset = 2.0;
  } else {
    v = 5.0 + 3.0 * noise(rng);
    offset = 15.0 * noise(rng);
    amp = std::fabs(10.0 * noise(rng));
    mode = static_cast<fc::EstimatorMode>(tick % 3);
  }
  const double crank = p.omega_opt_rad_s * std::clamp(v / p.v_switch_mps, -1.0, 1.0);
  const double theta = crank * t;
  fc::Estimate e{};
  e.valid = true;
  e.mode = mode;
  e.bike_speed_mps = v;
  e.wheel_speed_rad_s = v / d.wheel_radius_m + 0.02 * noise(rng);
  e.crank_speed_rad_s = crank + 0.05 * noise(rng);
  e.mg1_speed_rad_s =
      ((1.0 + d.rho) * e.wheel_speed_rad_s - d.k_ring_crank * crank) / (d.rho * d.k_mg1_sun) +
      0.5 * noise(rng);
  // Deruyter's shape, seed 002 sec. 5.3: T = T_max (0.5 sin(2 theta + phi) + 0.5) + T_off.
  e.cyclist_offset_nm = offset;
  e.cyclist_max_nm = amp;
  e.cyclist_phase_rad = -0.785;
  e.crank_angle_rad = theta;  // drives the stroke-envelope hold's half-turns
  e.cyclist_torque_nm = amp * (0.5 * std::sin(2.0 * theta - 0.785) + 0.5) + offset;
  if (t >= 18.0 && tick % 97 == 0) e.cyclist_torque_nm = std::numeric_limits<double>::quiet_NaN();
  return e;
}

// The stream, quantised once, fed to both laws (the float law gets the exact doubles of the Q
// words, so only the arithmetic differs): every decision flag identical on every tick, and the
// |MG1|, |MG2| differences within the error bound propagated tick by tick from the Q formats
// (docs/cvt-control.md, "Equivalence tolerance").
void check_equivalence(const fc::CadenceControlParams& fp, const std::vector<fc::Estimate>& stream,
                       bool all_branches) {
  const CadenceControlParams q = host::to_fixed(fp);
  fc::CadenceController flt(fp);
  CadenceController fix(q);
  const fc::DrivetrainParams& d = fp.drivetrain;
  const double willis_crank = d.k_ring_crank / (d.rho * d.k_mg1_sun);
  const double crank_mg1 = d.rho * d.k_mg1_sun / d.k_ring_crank;
  const double g = (1.0 + d.rho) / d.k_ring_crank;
  const double k_ind = d.k_mg1_sun * d.rho / d.k_ring_crank;
  const double alpha = fp.dt_s / fp.torque_rate_tau_s;
  double max_table_step = 0.0;
  for (std::size_t i = 0; i + 1 < fc::kSupportNodes; ++i) {
    max_table_step =
        std::max(max_table_step, std::fabs(flt.support_table()[i + 1] - flt.support_table()[i]));
  }

  double e_c = 0.0, e_mg1 = 0.0, e_f = 0.0;  // propagated bounds: crank state, MG1, filter
  int reached = 0;
  double worst_mg1 = 0.0, worst_mg2 = 0.0, worst_ratio = 0.0;
  int counts[6] = {};
  for (std::size_t tick = 0; tick < stream.size(); ++tick) {
    const Estimate qe = host::to_fixed(stream[tick]);
    const fc::Estimate de = host::to_double(qe);
    const fc::Command a = flt.step(de);
    const fc::Command b = host::to_double(fix.step(qe));
    const fc::ControlStatus& s = flt.status();
    const ControlStatus& z = fix.status();
    ASSERT_EQ(s.input_fault, z.input_fault) << tick;
    ASSERT_EQ(s.standstill, z.standstill) << tick;
    ASSERT_EQ(s.dead_zone, z.dead_zone) << tick;
    ASSERT_EQ(s.crank_hold, z.crank_hold) << tick;
    ASSERT_EQ(s.step_through, z.step_through) << tick;
    ASSERT_EQ(s.step_through_fallback, z.step_through_fallback) << tick;
    ASSERT_EQ(s.saturated, z.saturated) << tick;
    ASSERT_EQ(s.backpedal, z.backpedal) << tick;
    // The hold's decisions (half-turn, stop filter) are the same on every tick: the held
    // envelopes differ only by the envelope sum's rounding (two Q9_22 casts, <= 2 x 2^-23).
    ASSERT_NEAR(s.envelope_nm, z.envelope_nm.to_double(), 0x1p-22) << tick;
    counts[0] += s.crank_hold;
    counts[1] += s.step_through && !s.step_through_fallback;
    counts[2] += s.step_through_fallback;
    counts[3] += s.saturated;
    counts[4] += s.backpedal;
    counts[5] += s.input_fault;
    if (s.input_fault) {
      ASSERT_EQ(a.mg2_torque_target_nm, 0.0);
      ASSERT_EQ(b.mg2_torque_target_nm, 0.0);
      ASSERT_NEAR(a.mg1_speed_target_rad_s, b.mg1_speed_target_rad_s, e_mg1) << tick;
      continue;
    }
    const double v = std::fabs(de.bike_speed_mps);
    const double w = std::fabs(de.wheel_speed_rad_s);
    const double torque = de.cyclist_torque_nm;
    const double env = std::clamp(de.cyclist_offset_nm + de.cyclist_max_nm, -250.0, 250.0);

    // Request: C_v, C_T (Q1_30 roundings, Q5_26 inverse constants, Q8_23 threshold), then
    // omega_opt (Q8_23 constant) and two roundings.
    const double d_cv = kHalf1 + v * kHalf5;
    // C_T acts on the held stroke envelope: one of the previous envelopes (max and assignments
    // only), so it carries the same rounding as an instantaneous one.
    const double d_ct = kHalf1 + std::fabs(s.envelope_nm - fp.torque_threshold_nm) * kHalf5 +
                        kHalf8 / (fp.torque_full_nm - fp.torque_threshold_nm);
    const double e_req = fp.omega_opt_rad_s * (d_cv + d_ct + kHalf1) + 2.0 * kHalf8;
    // Rate limiter: on ramp ticks the state gains at most half an LSB of the quantised step;
    // once both laws sit on their requests the error is the request's.
    if (s.crank_target_rad_s == s.crank_request_rad_s) {
      e_c = (++reached >= 2) ? e_req : std::max(e_c, e_req);
    } else {
      reached = 0;
      e_c += kHalf6;
    }
    // Willis map (two Q5_26 constants, two Q12_19 roundings).
    // |crank target| <= max_crank_speed (the back-calculation clamps it).
    double e_m = willis_crank * e_c + (w + fp.max_crank_speed_rad_s) * kHalf5 + 2.0 * kHalf12;
    const double induced = k_ind * std::max(std::fabs(torque), std::fabs(env));
    if (s.dead_zone) e_m = 0.0;
    if (s.step_through_fallback) {
      e_m = e_mg1 + kHalf12;
    } else if (s.step_through) {
      // w* = min(w_max (1 - T_req / T_stall), P / T_req) with T_req = induced / 0.9.
      const double d_ind = std::max(std::fabs(torque), std::fabs(env)) * kHalf0 + kHalf8;
      const double req = induced / fp.step_through_target;
      const double d_req = d_ind / fp.step_through_target + induced * kHalf1 + kHalf8;
      const double e_lin =
          fp.mg1_max_speed_rad_s * (d_req / fp.mg1_stall_torque_nm + 2.0 * kHalf1 + req * kHalf1) +
          2.0 * kHalf12;
      const double e_pow = d.mg1_rated_power_w / (req * req) * d_req + kHalf16 / req + kHalf12;
      e_m = std::max(e_lin, e_pow);
    }
    if (s.saturated) e_m = kHalf12;
    e_mg1 = e_m;
    if (s.dead_zone || s.step_through || s.saturated) {
      // Two Q10_21 roundings (0.5 LSB = 2^-22 each) and the cast to Q6_25.
      e_c = w * kHalf5 + std::fabs(a.mg1_speed_target_rad_s) * kHalf0 + crank_mg1 * e_mg1 +
            2.0 * 0x1p-22 + kHalf6;
      reached = 0;
    }
    const double d_mg1 = std::fabs(a.mg1_speed_target_rad_s - b.mg1_speed_target_rad_s);
    ASSERT_LE(d_mg1, e_mg1) << tick;

    // MG2: filter (stable, gain 1 - alpha), rate, rider torque at the wheel, f_s table.
    e_f = (1.0 - alpha) * e_f + kHalf8 +
          std::fabs(s.torque_rate_nm_s) * fp.torque_rate_tau_s * kHalf1;
    const double e_rate = e_f / fp.torque_rate_tau_s +
                          std::fabs(s.torque_rate_nm_s) * fp.torque_rate_tau_s * kHalf8 + kHalf12;
    const double e_w = std::fabs(torque) * kHalf5 + kHalf12;
    double e_2 = 0.0;
    if (s.crank_hold) {
      e_2 = e_w + 2.0 * kHalf12;
    } else if (!s.backpedal) {
      const double d_fs = 2.0 * kHalf5 + kHalf6 * max_table_step;
      e_2 = std::fabs(g * torque) * d_fs + s.support_factor * e_w + kHalf12 +
            fp.diff_support_s * e_rate + std::fabs(s.torque_rate_nm_s) * kHalf5 + kHalf12;
    } else {
      e_2 = std::fabs(g * torque) * (kHalf5 + v * kHalf5 + 2.0 * kHalf1) + fp.regen_factor * e_w +
            3.0 * kHalf12 + fp.diff_support_s * e_rate + std::fabs(s.torque_rate_nm_s) * kHalf5;
    }
    e_2 += kHalf8;  // the final cast to Q8_23
    const double d_mg2 = std::fabs(a.mg2_torque_target_nm - b.mg2_torque_target_nm);
    ASSERT_LE(d_mg2, e_2) << tick;
    worst_mg1 = std::max(worst_mg1, d_mg1);
    worst_mg2 = std::max(worst_mg2, d_mg2);
    worst_ratio = std::max({worst_ratio, d_mg1 / e_mg1, d_mg2 / e_2});
  }
  // Every branch was exercised.
  if (all_branches) {
    for (int k = 0; k < 6; ++k) EXPECT_GT(counts[k], 0) << k;
  }
  std::printf(
      "equivalence: worst |dMG1| %.3g rad/s, worst |dMG2| %.3g N·m, worst error/bound %.3f\n",
      worst_mg1, worst_mg2, worst_ratio);
}

// GIVEN the synthetic 20 s stream through every branch WHEN both laws step it THEN flags are
// identical and the outputs within the propagated format bound
TEST_F(CadenceControllerFixedTest, MatchesFloatLawWithinFormatBound) {
  fp.diff_support_s = 0.02;  // exercise f_s^d too
  std::mt19937_64 rng(2026);
  std::vector<fc::Estimate> stream;
  for (int tick = 0; tick < 20000; ++tick) stream.push_back(synthetic(tick, rng, fp));
  check_equivalence(fp, stream, true);
}

// GIVEN Estimates recorded from closed-loop rides (simulator truth, float law: start from
// standstill, stop pedalling, backpedal) WHEN both laws step the recording THEN flags are
// identical and the outputs within the propagated format bound
TEST_F(CadenceControllerFixedTest, MatchesFloatLawOnRecordedRides) {
  std::vector<fc::Estimate> stream;
  for (const fc::Scenario& s :
       {fc::scenarios::start_from_standstill(), fc::scenarios::stop_pedalling_at_speed(),
        fc::scenarios::backpedal_at_speed()}) {
    fc::test_support::record_ride(s, fp, stream);
  }
  check_equivalence(fp, stream, false);
}

}  // namespace
}  // namespace ebike::fixed::cvt
