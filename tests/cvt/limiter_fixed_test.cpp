// Tests of the fixed-point CVT safety limiter (ebike/fixed/cvt/limiter.hpp): its own rules on Q
// values, and step-by-step equivalence with the float limiter (ebike/cvt/limiter.hpp) on random
// and closed-loop scenario inputs, within a bound propagated from the Q formats (derivation at
// `Bounds` below and in docs/cvt-control.md, "CVT safety limiter").
#include "ebike/fixed/cvt/limiter.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "cvt_truth_estimate.hpp"
#include "ebike/cvt/control.hpp"
#include "ebike/cvt/limiter.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/fixed/host/cvt_limiter_convert.hpp"

namespace ebike::fixed::cvt {
namespace {

namespace fc = ebike::cvt;

class CvtLimiterFixedTest : public ::testing::Test {
 protected:
  fc::CvtLimiterParams p{};
  CvtLimiterParams q = host::to_fixed(p);

  CvtLimiterInput in(double v_mps, double mg1, double mg2, std::uint8_t level = 3) const {
    fc::CvtLimiterInput i{};
    i.command = fc::Command{mg1, mg2};
    i.estimate.valid = true;
    i.estimate.bike_speed_mps = v_mps;
    i.estimate.wheel_speed_rad_s = v_mps / p.drivetrain.wheel_radius_m;
    i.assist_level = level;
    return host::to_fixed(i);
  }
};

// GIVEN NaN, +-inf and 1e300 in a command field, converted as the daemon does (from_measurement:
// NaN -> +max) WHEN stepped THEN the fixed limiter latches exactly as the float one does on the
// raw doubles, and its output is bounded
TEST_F(CvtLimiterFixedTest, NonFiniteCommandLatchesLikeFloat) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const double bad : {nan, inf, -inf, 1e300, -1e300}) {
    for (int which = 0; which < 2; ++which) {
      fc::CvtLimiterInput fi{};
      fi.command = fc::Command{which == 0 ? bad : 10.0, which == 1 ? bad : 5.0};
      fi.estimate.valid = true;
      fi.assist_level = 2;
      fc::CvtLimiter f(p);
      CvtLimiter x(q);
      f.step(fi);
      const Command c = x.step(host::to_fixed(fi));
      EXPECT_TRUE(f.latched());
      EXPECT_TRUE(x.latched());
      EXPECT_EQ(x.status().fault_bits, f.status().fault_bits);
      EXPECT_LE(abs(c.mg1_speed_target_rad_s), q.mg1_max_speed_rad_s);
      EXPECT_EQ(c.mg2_torque_target_nm, Torque{});
    }
  }
}

// GIVEN a NaN bike speed in the Estimate WHEN converted (saturated word) and stepped THEN MG2 is 0,
// nothing latches (as in the float core)
TEST_F(CvtLimiterFixedTest, NonFiniteEstimateZeroesMg2) {
  CvtLimiterInput i = in(3.0, 50.0, 20.0);
  i.estimate.bike_speed_mps = from_measurement<BikeSpeed>(std::nan(""));
  CvtLimiter x(q);
  for (int k = 0; k < 10; ++k) EXPECT_EQ(x.step(i).mg2_torque_target_nm, Torque{});
  EXPECT_FALSE(x.latched());
}

// GIVEN NaN, +-inf and +-1e300 in every field of the float Estimate, converted with
// from_measurement WHEN both limiters step it THEN they take the same decisions (latch: never;
// MG2 zeroed exactly when a speed field is bad) and the fixed output is bounded
TEST_F(CvtLimiterFixedTest, NonFiniteInEveryEstimateFieldLikeFloat) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  double fc::Estimate::*fields[] = {
      &fc::Estimate::cyclist_torque_nm, &fc::Estimate::cyclist_offset_nm,
      &fc::Estimate::cyclist_max_nm,    &fc::Estimate::cyclist_phase_rad,
      &fc::Estimate::crank_angle_rad,   &fc::Estimate::crank_speed_rad_s,
      &fc::Estimate::wheel_speed_rad_s, &fc::Estimate::bike_speed_mps,
      &fc::Estimate::mg1_speed_rad_s,   &fc::Estimate::gradient_rad};
  for (const double bad : {nan, inf, -inf, 1e300, -1e300}) {
    for (double fc::Estimate::*field : fields) {
      fc::CvtLimiterInput fi{};
      fi.command = fc::Command{80.0, 20.0};
      fi.estimate.valid = true;
      fi.estimate.bike_speed_mps = 3.0;
      fi.estimate.wheel_speed_rad_s = 3.0 / p.drivetrain.wheel_radius_m;
      fi.assist_level = 3;
      fi.estimate.*field = bad;
      fc::CvtLimiter f(p);
      CvtLimiter x(q);
      for (int k = 0; k < 10; ++k) {
        f.step(fi);
        const Command c = x.step(host::to_fixed(fi));
        ASSERT_LE(abs(c.mg1_speed_target_rad_s), q.mg1_max_speed_rad_s);
        ASSERT_LE(abs(c.mg2_torque_target_nm), q.mg2_max_torque_nm);
        ASSERT_EQ(x.latched(), f.latched());
        ASSERT_EQ(x.status().estimate_ok, f.status().estimate_ok);
        ASSERT_EQ(x.output().mg2_torque_target_nm == Torque{},
                  f.output().mg2_torque_target_nm == 0.0);
        // Normal mode: the cap is the (exact) 12 N·m word in both.
        ASSERT_EQ(x.output().mg1_torque_limit_nm.to_double(), f.output().mg1_torque_limit_nm);
      }
    }
  }
}

// GIVEN 200,000 inputs of random raw words in every Q field and random flags WHEN stepped THEN every
// fixed output is within +-mg1_max and +-mg2_max (a saturated word never escapes)
TEST_F(CvtLimiterFixedTest, RandomRawWordsBounded) {
  std::mt19937_64 rng(17);
  auto word = [&rng] { return static_cast<std::int64_t>(static_cast<std::int32_t>(rng())); };
  CvtLimiter x(q);
  for (int k = 0; k < 200000; ++k) {
    CvtLimiterInput i{};
    // Mostly plausible magnitudes (the low 24 bits), sometimes full-range words.
    const bool full = rng() % 8 == 0;
    const std::int64_t mask = full ? 0xFFFFFFFF : 0x00FFFFFF;
    i.command.mg1_speed_target_rad_s = MotorSpeed::from_raw(word() % (mask + 1));
    i.command.mg2_torque_target_nm = Torque::from_raw(word() % (mask + 1));
    i.estimate.bike_speed_mps = BikeSpeed::from_raw(word() % (mask * 16 + 1));
    i.estimate.wheel_speed_rad_s = ShaftSpeed::from_raw(word() % (mask * 64 + 1));
    i.estimate.valid = rng() % 8 != 0;
    i.assist_level = static_cast<std::uint8_t>(rng() % 6);
    i.brake = rng() % 16 == 0;
    i.force_safe = rng() % 64 == 0;
    const Command c = x.step(i);
    ASSERT_LE(abs(c.mg1_speed_target_rad_s), q.mg1_max_speed_rad_s) << k;
    ASSERT_LE(abs(c.mg2_torque_target_nm), q.mg2_max_torque_nm) << k;
    ASSERT_GE(c.mg1_torque_limit_nm, Torque{}) << k;
    ASSERT_LE(c.mg1_torque_limit_nm, q.mg1_max_torque_nm) << k;
    if (k % 1000 == 0) x.reset();
  }
}

// GIVEN the defaults converted WHEN the slews run THEN the steps are the Q words of rate x dt:
// MG2 2 N·m per tick exactly (2.0 is a Q8_23 word), MG1 within 0.5 LSB of Q12_19 of 4.18879 rad/s,
// the MG1 cap's rise within 0.5 LSB of Q8_23 (2^-24: from_double rounds to nearest) of
// T_max dt / T_safe = 0.06 N·m (the step error the equivalence tolerances take from this word)
TEST_F(CvtLimiterFixedTest, QuantisedSteps) {
  EXPECT_EQ(q.mg2_step_nm, Torque{2.0});
  EXPECT_NEAR(q.mg1_step_rad_s.to_double(), p.mg1_max_accel_rad_s2 * p.dt_s, 0x1p-20);
  EXPECT_NEAR(q.mg1_cap_step_nm.to_double(), p.mg1_max_torque_nm * p.dt_s / p.safe_stop_time_s,
              0x1p-24);
  CvtLimiter x(q);
  const Command c = x.step(in(2.0, 300.0, 30.0));
  EXPECT_EQ(c.mg2_torque_target_nm, Torque{2.0});
  EXPECT_EQ(c.mg1_speed_target_rad_s, q.mg1_step_rad_s);
}

// GIVEN invalid float parameters WHEN converted THEN the fixed limiter refuses them as the float
// one does (permanent safe mode, zero output)
TEST_F(CvtLimiterFixedTest, BadConfigRefusedLikeFloat) {
  fc::CvtLimiterParams bad{};
  bad.mg2_max_rate_nm_s = -1.0;
  CvtLimiter x(host::to_fixed(bad));
  EXPECT_TRUE(x.latched());
  const Command c = x.step(in(2.0, 100.0, 10.0));
  EXPECT_EQ(c.mg1_speed_target_rad_s, MotorSpeed{});
  EXPECT_EQ(c.mg2_torque_target_nm, Torque{});
  EXPECT_EQ(c.mg1_torque_limit_nm, Torque{});  // MG1 free
}

// GIVEN a hand-built fixed parameter struct (config_ok set) with a zero stop window or a zero
// stop torque WHEN a limiter is built THEN it refuses it (latched, MG1 free) as the float core's
// crank-stop check refuses either, instead of running without a stop brake; the same struct with
// both intact is accepted
TEST_F(CvtLimiterFixedTest, HandBuiltParamsWithoutAStopBrakeRefused) {
  EXPECT_FALSE(CvtLimiter(q).latched());
  CvtLimiterParams no_window = q;
  no_window.stop_ticks = 0;
  CvtLimiterParams no_torque = q;
  no_torque.mg1_safe_stop_torque_nm = Torque{};
  for (const CvtLimiterParams& bad : {no_window, no_torque}) {
    ASSERT_TRUE(bad.config_ok);
    CvtLimiter x(bad);
    EXPECT_TRUE(x.latched());
    EXPECT_EQ(x.step(in(2.0, 100.0, 10.0)).mg1_torque_limit_nm, Torque{});
  }
}

// --- Equivalence -------------------------------------------------------------------------------
//
// Both limiters get the same Q words (the float one their exact doubles), so only the arithmetic
// and the parameter conversion differ. Per tick, with e the previous output difference:
// - a slew is non-expansive in its state: |slew(a, t, s) - slew(b, t', s')| <= max(|t - t'|,
//   |a - b| + |s - s'|), and a clamp to +-B by max(|x - y|, |B - B'|); so errors do not add up
//   except through the quantised step, once per slewing tick.
// - MG1: step and bounds are from_double words (<= 0.5 LSB = 2^-20 rad/s each); the freewheel
//   target is 14.6 (Q5_26, <= 2^-27) x |w| <= 100, rounded to Q12_19: <= 100 2^-27 + 2^-20.
//   e1 <- max(dt1, e1 + 2^-20), dt1 = 2 2^-20 + 100 2^-27 (target and clamp bound).
// - MG2: step 2.0 and bound 40 are exact words; P = 250 exact in Q16_15. The bound is
//   40 x fade (Q1_30) or P / |w| (one division, <= 0.5 LSB of Q8_23). The fade's error:
//   inv_fade (1.8, Q5_26) x (v_cut rounding 2^-24 + v_wheel product rounding 2^-24 + |w| x radius
//   rounding 2^-32) + |v_cut - v| x 2^-27 + Q1_30 rounding 2^-31; times 40, plus the product's
//   rounding 2^-24. e2 <- max(dB, e2 + 0) with dB that, or 2^-24 for the power division.
// - MG1 torque cap (docs/cvt-control.md "The stop brake", "Fixed point"). The base cap
//   b = min(limit, b_prev + step) is non-expansive, so with the previous tick's actual
//   difference: |db| <= max(dC, |db_prev| + |d step| + 2^-50), 2^-50 the float core's own
//   rounding of b_prev + step (half an ulp of a double below 16). The limit is T_max (normal), 0
//   (no estimate) or min(T_max, P / |w_fw|) in safe mode, both cores computing P / |w_fw| as
//   P' / |w_wheel| with P' = P (rho K_ms) / (1 + rho) = 1.71 W (Q16_15) and the same wheel word;
//   used only where it is <= T_max, i.e. |w_wheel| >= P' / T_max, so its error is
//   <= (T_max / P') |d P'| + 2^-24 (the division, correctly rounded). The parameters' own
//   conversion errors (|d T_max|, |d T_stop|, |d P'|, |d step|) are those of their from_double
//   words.
//   The brake: every operation of the rule is a min / max / sum, non-expansive, and the fixed
//   twin's sums are exact integers, so one step's error is bounded by the previous step's
//   ACTUAL state differences (read from both cores: L, R; the run's I and A mirrored here from
//   each core's own caps, exactly as the cores sum them):
//     out of safe mode:  |dI'| <= max(|dI| + |da| + 2^-43, W |d T_stop|),  |dA'| <= max(|dA|, |da|)
//     entry:             |dL'| <= max(|d T_stop|, |dA|, |dL|, |dR|),
//                        R' = min(T_stop W, R + I): |dR'| <= max(|dR| + |dI| + 2^-43, W |d T_stop|)
//     safe tick:         beta = min(L, R): |d beta| <= max(|dL|, |dR|);
//                        R' = max(R - L, 0): |dR'| <= |dR| + |dL| + 2^-43 + 2^-23
//     applied:           a = min(T_max, max(b, beta)): |da| <= max(|d T_max|, |db|, |d beta|)
//   (2^-43: half an ulp of a float sum below 1024 N·m x ticks; 2^-23: the float core's "spent"
//   threshold). No ceil, so no tick of brake length can differ at full level: stop_window
//   may differ only on a tick whose brake torque is within |d beta| of 0 (a residue), counted.
// - Decisions at a threshold (fade 1 / 0, driving sign, power check, the cap's T_max |w| > P)
//   can differ by one rounding, but every rule is continuous there, so the output difference
//   stays within the same bound.
struct Bounds {
  double mg1 = 0.0;
  double mg2 = 0.0;
  double cap = 0.0;
};

struct Worst {
  double mg1 = 0.0;
  double mg2 = 0.0;
  double cap = 0.0;
  std::size_t capped_ticks = 0;
  double ratio = 0.0;
  std::size_t ticks = 0;
  std::size_t safe_ticks = 0;
  std::size_t fade_ticks = 0;
  std::size_t power_ticks = 0;
  std::size_t entries = 0;            // safe-mode entries (brakes sized)
  std::size_t brake_ticks = 0;        // float ticks with a brake
  std::size_t stop_flag_differs = 0;  // ticks whose stop_window differs (a residue only)
  double impulse = 0.0;               // worst |dR|, N·m x ticks
};

void compare(const std::vector<fc::CvtLimiterInput>& inputs, const fc::CvtLimiterParams& p,
             Worst& w) {
  fc::CvtLimiter f(p);
  const CvtLimiterParams q = host::to_fixed(p);
  CvtLimiter x(q);
  Bounds e{};
  const double inv_fade = 1.0 / p.cutoff_fade_mps;
  // Conversion errors of the cap's parameters (their from_double words).
  const double d_tmax = std::fabs(q.mg1_max_torque_nm.to_double() - p.mg1_max_torque_nm);
  const double t_stop = std::min(p.mg1_safe_stop_torque_nm, p.mg1_max_torque_nm);
  const double d_tstop =
      std::fabs(min(q.mg1_safe_stop_torque_nm, q.mg1_max_torque_nm).to_double() - t_stop);
  const double pw = p.safe_drive_power_w / fc::freewheel_mg1_per_wheel(p.drivetrain);
  const double d_p = std::fabs(q.safe_cap_wheel_w.to_double() - pw);
  const double d_step =
      std::fabs(q.mg1_cap_step_nm.to_double() - p.mg1_max_torque_nm * p.dt_s / p.safe_stop_time_s);
  const double tmax = p.mg1_max_torque_nm;
  const double ticks_w = static_cast<double>(q.stop_ticks);
  // The run's impulse and peak, mirrored from each core's own caps (as the cores start: after a
  // normal ride, I = T_stop W, A = T_max).
  double i_f = t_stop * ticks_w, a_f = tmax;
  std::int64_t i_x = std::int64_t{min(q.mg1_safe_stop_torque_nm, q.mg1_max_torque_nm).raw()} *
                     std::int64_t{q.stop_ticks};
  const std::int64_t i_x_max = i_x;
  Torque a_x = q.mg1_max_torque_nm;
  double db_prev = 0.0, dl_prev = 0.0, dr_prev = 0.0;
  bool prev_safe = false;
  const double lsb_ticks = 0x1p-23;  // the fixed twin's impulse unit, N·m x tick
  for (const fc::CvtLimiterInput& raw : inputs) {
    const CvtLimiterInput qi = host::to_fixed(raw);
    // The float limiter sees the exact doubles of the Q words.
    fc::CvtLimiterInput fi = raw;
    fi.command = host::to_double(qi.command);
    fi.estimate = host::to_double(qi.estimate);
    const fc::Command a = f.step(fi);
    const fc::Command b = host::to_double(x.step(qi));
    const double wheel = std::fabs(fi.estimate.wheel_speed_rad_s);
    const double dt1 = 2.0 * 0x1p-20 + 100.0 * 0x1p-27;
    e.mg1 = std::max(dt1, e.mg1 + 0x1p-20);
    const double v =
        std::max(std::fabs(fi.estimate.bike_speed_mps), wheel * p.drivetrain.wheel_radius_m);
    const double dfade = inv_fade * (0x1p-24 + 0x1p-24 + std::min(wheel, 100.0) * 0x1p-32) +
                         std::fabs(p.assist_cutoff_speed_mps - v) * 0x1p-27 + 0x1p-31;
    const double db = p.mg2_max_torque_nm * dfade + 0x1p-24 + 0x1p-24;
    e.mg2 = std::max(db, e.mg2);
    ASSERT_EQ(f.status().safe_mode, x.status().safe_mode) << w.ticks;
    ASSERT_EQ(f.latched(), x.latched()) << w.ticks;
    const double d1 = std::fabs(a.mg1_speed_target_rad_s - b.mg1_speed_target_rad_s);
    const double d2 = std::fabs(a.mg2_torque_target_nm - b.mg2_torque_target_nm);
    ASSERT_LE(d1, e.mg1) << w.ticks;
    ASSERT_LE(d2, e.mg2) << w.ticks;

    // The MG1 torque cap: base, brake, applied (bounds above).
    const double a_cap = f.output().mg1_torque_limit_nm;
    const double b_cap = x.output().mg1_torque_limit_nm.to_double();
    const double cap_diff = std::fabs(a_cap - b_cap);
    const double d_base =
        std::fabs(f.status().mg1_base_cap_nm - x.status().mg1_base_cap_nm.to_double());
    const double d_power = tmax / pw * d_p + 0x1p-24;
    e.cap = std::max({d_tmax, d_power, db_prev + d_step + 0x1p-50});
    ASSERT_LE(d_base, e.cap) << w.ticks;
    const double dl = std::fabs(f.brake_level_nm() - x.brake_level_nm().to_double());
    const double dr = std::fabs(f.brake_impulse_nm_ticks() -
                                static_cast<double>(x.brake_impulse_q23_ticks()) * lsb_ticks);
    const bool safe = f.status().safe_mode;
    const double di = std::fabs(i_f - static_cast<double>(i_x) * lsb_ticks);
    const double da = std::fabs(a_f - a_x.to_double());
    if (safe) {
      double dl0 = dl_prev, dr0 = dr_prev;  // L, R as the tick's brake saw them
      if (!prev_safe) {
        dl0 = std::max({d_tstop, da, dl_prev, dr_prev});
        dr0 = std::max(dr_prev + di + 0x1p-43, ticks_w * d_tstop);
        i_f = 0.0;
        i_x = 0;
        a_f = 0.0;
        a_x = Torque{};
      }
      ASSERT_LE(dl, dl0) << w.ticks;
      const double d_beta =
          std::fabs(f.status().mg1_brake_nm - x.status().mg1_brake_nm.to_double());
      ASSERT_LE(d_beta, std::max(dl0, dr0)) << w.ticks;
      ASSERT_LE(dr, dr0 + dl0 + 0x1p-43 + 0x1p-23) << w.ticks;
      ASSERT_LE(cap_diff, std::max({d_tmax, d_base, d_beta})) << w.ticks;
      if (f.status().stop_window != x.status().stop_window) {
        ++w.stop_flag_differs;
        ASSERT_LE(std::max(f.status().mg1_brake_nm, x.status().mg1_brake_nm.to_double()),
                  std::max(dl0, dr0))
            << w.ticks << ": only a residue of a brake may end a tick apart";
      }
      if (f.status().stop_window) ++w.brake_ticks;
    } else {
      ASSERT_LE(cap_diff, d_base) << w.ticks;
      i_f = std::min(t_stop * ticks_w, i_f + a_cap);
      a_f = std::max(a_f, a_cap);
      i_x = std::min(i_x_max, i_x + x.output().mg1_torque_limit_nm.raw());
      a_x = max(a_x, x.output().mg1_torque_limit_nm);
      const double di_new = std::fabs(i_f - static_cast<double>(i_x) * lsb_ticks);
      ASSERT_LE(di_new, std::max(di + cap_diff + 0x1p-43, ticks_w * d_tstop)) << w.ticks;
    }
    if (safe && !prev_safe) ++w.entries;
    prev_safe = safe;
    db_prev = d_base;
    dl_prev = dl;
    dr_prev = dr;
    ASSERT_EQ(f.status().mg1_torque_cap_nm, a_cap);
    ASSERT_EQ(x.status().mg1_torque_cap_nm, x.output().mg1_torque_limit_nm);
    w.mg1 = std::max(w.mg1, d1);
    w.mg2 = std::max(w.mg2, d2);
    w.cap = std::max(w.cap, cap_diff);
    w.impulse = std::max(w.impulse, dr);
    if (a_cap < tmax) ++w.capped_ticks;
    // (The cap's ratio is not in it: while the cap rises its bound is the previous difference plus
    // the step word's error, which that difference then meets exactly.)
    w.ratio = std::max({w.ratio, d1 / e.mg1, d2 / e.mg2});
    ++w.ticks;
    if (f.status().safe_mode) ++w.safe_ticks;
    if (f.status().speed_cut) ++w.fade_ticks;
    if (f.status().power_limited) ++w.power_ticks;
  }
}

// GIVEN 100,000 random inputs (speeds across the cut-off, commands across their bounds, random
// level / brake / safe flags, bursts of each) WHEN both limiters step them THEN safe mode and
// latching agree on every tick and MG1 / MG2 differ by no more than the propagated format bound
TEST_F(CvtLimiterFixedTest, MatchesFloatOnRandomInputs) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<fc::CvtLimiterInput> inputs;
  fc::CvtLimiterInput cur{};
  cur.estimate.valid = true;
  cur.assist_level = 3;
  for (int k = 0; k < 100000; ++k) {
    // Change one thing at a time, so that slews and holds run for a while between changes.
    switch (rng() % 8) {
      case 0:
        cur.command.mg1_speed_target_rad_s = 1.2 * p.mg1_max_speed_rad_s * u(rng);
        break;
      case 1:
        cur.command.mg2_torque_target_nm = 1.2 * p.mg2_max_torque_nm * u(rng);
        break;
      case 2: {
        const double v = 4.0 + 4.0 * u(rng);  // 0..8 m/s: through fade and cut-off
        cur.estimate.bike_speed_mps = v;
        cur.estimate.wheel_speed_rad_s = v / p.drivetrain.wheel_radius_m * (1.0 + 0.05 * u(rng));
        break;
      }
      case 3:
        if (rng() % 50 == 0) cur.force_safe = !cur.force_safe;
        break;
      case 4:
        if (rng() % 50 == 0) cur.brake = !cur.brake;
        break;
      case 5:
        if (rng() % 100 == 0) cur.assist_level = static_cast<std::uint8_t>(rng() % 6);
        break;
      case 6:
        if (rng() % 200 == 0) cur.estimate.valid = !cur.estimate.valid;
        break;
      default:
        break;
    }
    inputs.push_back(cur);
  }
  Worst w;
  compare(inputs, p, w);
  EXPECT_GT(w.safe_ticks, 1000u);
  EXPECT_GT(w.fade_ticks, 1000u);
  EXPECT_GT(w.power_ticks, 200u);
  EXPECT_GT(w.capped_ticks, 1000u);
  std::printf(
      "random: %zu ticks, worst |dMG1| %.2e rad/s, |dMG2| %.2e N m, |dcap| %.2e N m, "
      "error/bound %.2f\n",
      w.ticks, w.mg1, w.mg2, w.cap, w.ratio);
}

// GIVEN 30,000 ticks of flapping force_safe (1:1, 1:2, 3:1 and random toggling, each burst
// after a normal run or a long safe episode, speeds 0..34 km/h, a NaN wheel speed now and then)
// WHEN both limiters step them THEN safe mode agrees on every tick, every step of the cap's base,
// brake and applied value is within the bound propagated from the previous tick's actual state
// differences, and stop_window differs only on ticks whose brake is a residue within that bound
TEST_F(CvtLimiterFixedTest, MatchesFloatOnFlappingForceSafe) {
  std::mt19937_64 rng(29);
  std::vector<fc::CvtLimiterInput> inputs;
  fc::CvtLimiterInput cur{};
  cur.estimate.valid = true;
  cur.assist_level = 3;
  cur.command = fc::Command{100.0, 10.0};
  while (inputs.size() < 30000) {
    const double v = static_cast<double>(rng() % 3400) / 360.0;
    cur.estimate.bike_speed_mps = v;
    cur.estimate.wheel_speed_rad_s = v / p.drivetrain.wheel_radius_m;
    const std::uint64_t lead = rng() % 3;  // what precedes the burst
    for (int k = 0; k < (lead == 0 ? 300 : 40); ++k) {
      cur.force_safe = lead == 2;
      inputs.push_back(cur);
    }
    const std::uint64_t kind = rng() % 4;
    const int len = 50 + static_cast<int>(rng() % 500);
    for (int k = 0; k < len; ++k) {
      if (kind == 0) cur.force_safe = k % 2 == 0;
      if (kind == 1) cur.force_safe = k % 3 == 0;
      if (kind == 2) cur.force_safe = k % 4 != 0;
      if (kind == 3) cur.force_safe = rng() % 2 == 0;
      fc::CvtLimiterInput i = cur;
      if (rng() % 101 == 0) i.estimate.wheel_speed_rad_s = std::nan("");
      inputs.push_back(i);
    }
  }
  Worst w;
  compare(inputs, p, w);
  EXPECT_GT(w.entries, 5000u);
  EXPECT_GT(w.brake_ticks, 5000u);
  EXPECT_LE(w.stop_flag_differs, w.entries);
  std::printf(
      "flapping: %zu ticks, %zu entries, %zu brake ticks, worst |dcap| %.2e N m, |dR| %.2e N m "
      "tick, stop_window differs on %zu ticks\n",
      w.ticks, w.entries, w.brake_ticks, w.cap, w.impulse, w.stop_flag_differs);
}

// GIVEN the float law's commands and truth Estimates recorded from closed-loop rides (start from
// standstill past the 25 km/h cut-off; stop pedalling at 20 km/h with safe mode forced from 1 s to
// 1.5 s and the brake at 3 s) WHEN both limiters step them THEN they agree within the same bound
TEST_F(CvtLimiterFixedTest, MatchesFloatOnScenarioInputs) {
  std::vector<fc::CvtLimiterInput> inputs;
  for (int ride = 0; ride < 2; ++ride) {
    const fc::Scenario s = ride == 0 ? fc::scenarios::start_from_standstill()
                                     : fc::scenarios::stop_pedalling_at_speed();
    fc::Simulator sim(s);
    fc::CadenceController law{};
    fc::CvtLimiter lim(p);
    fc::Truth t = sim.truth();
    const auto ticks = static_cast<std::size_t>(std::llround(s.duration_s / s.dt_s));
    for (std::size_t k = 0; k < ticks; ++k) {
      const fc::Estimate e = ebike::cvt::test_support::estimate_from(t);
      fc::CvtLimiterInput i{};
      i.command = law.step(e);
      i.estimate = e;
      i.assist_level = 3;
      const double time = t.time_s;
      i.force_safe = ride == 1 && time >= 1.0 && time < 1.5;
      i.brake = ride == 1 && time >= 3.0 && time < 3.2;
      inputs.push_back(i);
      t = sim.step(lim.step(i)).truth;
    }
  }
  Worst w;
  compare(inputs, p, w);
  EXPECT_GT(w.safe_ticks, 400u);
  EXPECT_GT(w.fade_ticks, 100u);
  EXPECT_GT(w.power_ticks, 100u);
  EXPECT_GT(w.capped_ticks, 400u);
  std::printf(
      "scenario: %zu ticks, worst |dMG1| %.2e rad/s, |dMG2| %.2e N m, |dcap| %.2e N m, "
      "error/bound %.2f\n",
      w.ticks, w.mg1, w.mg2, w.cap, w.ratio);
}

}  // namespace
}  // namespace ebike::fixed::cvt
