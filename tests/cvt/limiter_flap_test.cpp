// A flapping force_safe and the CVT limiter's stop brake (ebike/cvt/limiter.hpp, its fixed twin
// ebike/fixed/cvt/limiter.hpp; rule and bound in docs/cvt-control.md "The stop brake"). The
// brake is sized on each safe entry from the run out of safe mode just ended (level L =
// max(min(T_stop, the run's peak cap), the pending brake's next torque), impulse R = min(T_stop W,
// R_pending + the run's sum of caps)), so a force_safe that toggles gets back only what its exits
// had, and an exit in the middle of a brake adds to what is still pending. The bound tested here,
// for any force_safe pattern and any interval K of ticks (S its safe ticks, O the others, w_max
// the largest |w_fw| in K):
//   E_K = sum_K cap |w_fw| dt <= P_safe t_S + w_max dt (2 T_stop W + 2 sum_O cap)
// (the safe cap c has c |w_fw| <= P_safe; the brake's torques in K sum to at most R + I at K's
// start, each <= T_stop W, plus the caps of K's exits). Cap x |w_fw| is the drive power the gear
// set can put into the wheel whoever pushes (the MG1 torque cap's derivation).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "ebike/cvt/limiter.hpp"
#include "ebike/fixed/cvt/limiter.hpp"
#include "ebike/fixed/host/cvt_limiter_convert.hpp"

namespace ebike::cvt {
namespace {

struct Tick {
  double v_mps = 0.0;  // the true bike speed
  bool safe = false;   // force_safe
  bool valid = true;   // the Estimate's flag
  bool nan = false;    // a NaN wheel speed in the Estimate
};

struct Trace {
  std::vector<double> cap;    // the applied cap, N·m
  std::vector<bool> stop;     // status().stop_window
  std::vector<double> brake;  // status().mg1_brake_nm: the brake torque beta, N·m
};

class CvtLimiterFlapTest : public ::testing::Test {
 protected:
  CvtLimiterParams p{};
  const DrivetrainParams& d = p.drivetrain;

  CvtLimiterInput in(const Tick& t) const {
    CvtLimiterInput i{};
    i.estimate.valid = t.valid;
    i.estimate.mode = EstimatorMode::kSine;
    i.estimate.bike_speed_mps = t.v_mps;
    i.estimate.wheel_speed_rad_s =
        t.nan ? std::numeric_limits<double>::quiet_NaN() : t.v_mps / d.wheel_radius_m;
    i.assist_level = 3;
    i.force_safe = t.safe;
    return i;
  }
  // Willis with the crank still (seed 002 sec. 2.1.2): rho K_ms w_mg1 = (1 + rho) w_wheel.
  double w_fw(double v_mps) const {
    return std::fabs((1.0 + d.rho) * (v_mps / d.wheel_radius_m) / (d.rho * d.k_mg1_sun));
  }
  double power_cap(double v_mps) const {
    const double w = w_fw(v_mps);
    return w > 0.0 ? std::min(p.mg1_max_torque_nm, p.safe_drive_power_w / w) : p.mg1_max_torque_nm;
  }
  double rise_step() const { return p.mg1_max_torque_nm * p.dt_s / p.safe_stop_time_s; }
  // The fixed step word's error (<= 2^-24, limiter_fixed_test's QuantisedSteps).
  double step_error() const {
    return std::fabs(fixed::host::to_fixed(p).mg1_cap_step_nm.to_double() - rise_step());
  }
  int stop_ticks() const { return static_cast<int>(std::llround(p.safe_stop_time_s / p.dt_s)); }
  // The fixed cap's error against the float rule's values, per tick: the target's conversion
  // error (T_max / P') |dP'| + 2^-24 (docs/cvt-control.md "Fixed point") and the step word's.
  double fixed_cap_tol() const {
    const fixed::cvt::CvtLimiterParams q = fixed::host::to_fixed(p);
    const double p_prime = p.safe_drive_power_w / freewheel_mg1_per_wheel(d);
    return p.mg1_max_torque_nm / p_prime * 0x1p-16 + 0x1p-24 +
           std::fabs(q.mg1_cap_step_nm.to_double() - rise_step());
  }

  Trace run_float(const std::vector<Tick>& ticks) const {
    CvtLimiter l(p);
    Trace t;
    for (const Tick& k : ticks) {
      t.cap.push_back(l.step(in(k)).mg1_torque_limit_nm);
      t.stop.push_back(l.status().stop_window);
      t.brake.push_back(l.status().mg1_brake_nm);
    }
    return t;
  }
  Trace run_fixed(const std::vector<Tick>& ticks) const {
    fixed::cvt::CvtLimiter l(fixed::host::to_fixed(p));
    Trace t;
    for (const Tick& k : ticks) {
      t.cap.push_back(l.step(fixed::host::to_fixed(in(k))).mg1_torque_limit_nm.to_double());
      t.stop.push_back(l.status().stop_window);
      t.brake.push_back(l.status().mg1_brake_nm.to_double());
    }
    return t;
  }

  // The derived bound's two sides over ticks [from, to): E_K and its bound, both in J; slack_nm
  // per safe tick for the fixed twin's safe cap (its c |w_fw| may exceed P_safe by its error).
  struct Energy {
    double e_j = 0.0;
    double bound_j = 0.0;
  };
  Energy energy(const std::vector<Tick>& ticks, const Trace& t, std::size_t from, std::size_t to,
                double slack_nm) const {
    double w_max = 0.0, t_safe_s = 0.0, out_sum = 0.0, slack = 0.0;
    Energy e;
    for (std::size_t k = from; k < to; ++k) {
      const double w = w_fw(ticks[k].v_mps);
      w_max = std::max(w_max, w);
      e.e_j += t.cap[k] * w * p.dt_s;
      if (ticks[k].safe) {
        t_safe_s += p.dt_s;
        slack += slack_nm * w * p.dt_s;
      } else {
        out_sum += t.cap[k];
      }
    }
    const double t_stop_w = std::min(p.mg1_safe_stop_torque_nm, p.mg1_max_torque_nm) * stop_ticks();
    // + 1e-9 relative: the float core's own rounding of P' / |w_wheel| and of its sums.
    e.bound_j =
        (p.safe_drive_power_w * t_safe_s + w_max * p.dt_s * (2.0 * t_stop_w + 2.0 * out_sum)) *
            (1.0 + 1e-9) +
        slack;
    return e;
  }
};

// GIVEN a normal ride at 20 km/h, then force_safe toggling every tick for 2 s WHEN both cores run
// it THEN T_stop is applied on exactly 211 ticks in all, not re-armed: the normal ride's brake
// (R = T_stop W = 600 N·m·ticks) spends T_stop per safe tick and each one-tick exit adds
// e = c + step = 0.168 N·m·ticks, so before safe tick j R = 600 - (j - 1)(3 - e); tick j is at
// T_stop while the pending R after tick j - 1 keeps the level, R - 3 >= 3, i.e. for
// j <= 2 + floor((T_stop W - 2 T_stop) / (T_stop - e)) = 2 + floor(594 / 2.832) = 211 (then one
// partial tick, 597 - 210 (3 - e) = 2.26 N·m). In the last second every tick's cap is c + step (the
// base cap alternates c and c + step, each brake is the one-tick exit's c + step): mean drive power
// P_safe + step |w_fw| = 25 + 0.06 x 231.6 = 38.9 W (the old re-armed window: about T_stop |w_fw|
// = 695 W), within the general bound too
TEST_F(CvtLimiterFlapTest, OneToOneFlappingSpendsTheStopWindowOnceAndBoundsThePower) {
  const double v = 20.0 / 3.6;
  std::vector<Tick> ticks(100, Tick{v, false});
  for (int k = 0; k < 2000; ++k) ticks.push_back(Tick{v, k % 2 == 0});
  const double c = power_cap(v);
  const double w = w_fw(v);
  const double t_stop = p.mg1_safe_stop_torque_nm;
  const double exit_impulse = c + rise_step();
  const int expected_stop_ticks =
      2 + static_cast<int>(
              std::floor((t_stop * stop_ticks() - 2.0 * t_stop) / (t_stop - exit_impulse)));
  ASSERT_EQ(expected_stop_ticks, 211);  // the defaults: 2 + floor(594 / 2.832), the sum's cost
  for (const bool fixed_core : {false, true}) {
    const Trace t = fixed_core ? run_fixed(ticks) : run_float(ticks);
    const double tol = fixed_core ? fixed_cap_tol() : 1e-12;
    int stop_torque_ticks = 0;
    for (std::size_t k = 100; k < ticks.size(); ++k) {
      if (t.cap[k] >= t_stop - tol) ++stop_torque_ticks;
    }
    EXPECT_EQ(stop_torque_ticks, expected_stop_ticks) << (fixed_core ? "fixed" : "float");
    const std::size_t last = ticks.size() - 1000;
    double e_j = 0.0;
    for (std::size_t k = last; k < ticks.size(); ++k) {
      ASSERT_NEAR(t.cap[k], c + rise_step(), tol) << k << (fixed_core ? " fixed" : " float");
      e_j += t.cap[k] * w * p.dt_s;
    }
    const double mean_w = e_j / (1000.0 * p.dt_s);
    EXPECT_LE(mean_w, p.safe_drive_power_w + (rise_step() + tol) * w + 1e-9);
    EXPECT_LT(mean_w, 40.0);
    const Energy e = energy(ticks, t, last, ticks.size(), fixed_core ? fixed_cap_tol() : 0.0);
    EXPECT_LE(e.e_j, e.bound_j);
    std::printf(
        "%s, 1:1 flapping at 20 km/h: T_stop on %d ticks, last second %.1f W (bound %.1f W)\n",
        fixed_core ? "fixed" : "float", stop_torque_ticks, mean_w, e.bound_j);
  }
}

// GIVEN a normal ride at 20 km/h WHEN safe mode is forced and held THEN both cores give what the
// window always gave: T_stop (the exact 3 N·m word in fixed) for exactly W ticks with
// stop_window, then the safe cap c = P_safe / |w_fw| without it
TEST_F(CvtLimiterFlapTest, NormalRideThenSafeModeIsUnchanged) {
  const double v = 20.0 / 3.6;
  std::vector<Tick> ticks(300, Tick{v, false});
  for (int k = 0; k < stop_ticks() + 50; ++k) ticks.push_back(Tick{v, true});
  for (const bool fixed_core : {false, true}) {
    const Trace t = fixed_core ? run_fixed(ticks) : run_float(ticks);
    for (int k = 0; k < stop_ticks() + 50; ++k) {
      const auto i = static_cast<std::size_t>(300 + k);
      if (k < stop_ticks()) {
        ASSERT_EQ(t.cap[i], p.mg1_safe_stop_torque_nm) << k;
        ASSERT_TRUE(t.stop[i]) << k;
      } else {
        ASSERT_NEAR(t.cap[i], power_cap(v), fixed_core ? fixed_cap_tol() : 1e-12) << k;
        ASSERT_FALSE(t.stop[i]) << k;
      }
    }
  }
}

// GIVEN a normal ride at 20 km/h, 100 safe ticks (T_stop W = 600 N·m·ticks pending, 300 of it
// spent), an exit of k ticks (its caps c + j step, j = 1..k: I = k c + step k (k + 1) / 2) and safe
// mode held again WHEN both cores run it THEN the second episode's brake torques sum to exactly
// min(T_stop W, 300 + I): k = 98 gives 600 (saturated; a 130 rpm crank may need up to
// min(490, 190 + I) = 490, the max() merge gave 301.6), k = 20 gives 314.8 (not saturated)
TEST_F(CvtLimiterFlapTest, AnExitDuringAPendingBrakeAddsItsImpulse) {
  const double v = 20.0 / 3.6;
  const double c = power_cap(v);
  const double t_stop_w = p.mg1_safe_stop_torque_nm * stop_ticks();
  for (const int k_out : {98, 20}) {
    std::vector<Tick> ticks(300, Tick{v, false});
    for (int k = 0; k < 100; ++k) ticks.push_back(Tick{v, true});
    for (int k = 0; k < k_out; ++k) ticks.push_back(Tick{v, false});
    const std::size_t second = ticks.size();
    for (int k = 0; k < 2 * stop_ticks() + 100; ++k) ticks.push_back(Tick{v, true});
    const double kd = static_cast<double>(k_out);
    const double exit_impulse = kd * c + rise_step() * kd * (kd + 1.0) / 2.0;
    const double pending = t_stop_w - 100.0 * p.mg1_safe_stop_torque_nm;
    for (const bool fixed_core : {false, true}) {
      const Trace t = fixed_core ? run_fixed(ticks) : run_float(ticks);
      // The first episode spent T_stop on each of its 100 ticks (exact words in both cores).
      for (std::size_t i = 300; i < 400; ++i) ASSERT_EQ(t.brake[i], p.mg1_safe_stop_torque_nm) << i;
      // The exit's own impulse from each core's caps, against its derivation (per-tick error
      double exit_sum = 0.0;
      for (std::size_t i = 400; i < second; ++i) exit_sum += t.cap[i];
      // <= fixed_cap_tol, k ticks, plus the step word's error summed along the ramp).
      ASSERT_NEAR(exit_sum, exit_impulse,
                  fixed_core ? kd * fixed_cap_tol() + kd * (kd + 1.0) / 2.0 * step_error() : 1e-9);
      double brake_sum = 0.0;
      for (std::size_t i = second; i < ticks.size(); ++i) brake_sum += t.brake[i];
      // Q8_23 words x ticks sum exactly in a double (< 2^30 LSB): the fixed twin's to 1e-9 too.
      EXPECT_NEAR(brake_sum, std::min(t_stop_w, pending + exit_sum), 1e-9)
          << k_out << (fixed_core ? " fixed" : " float");
      // What the crank can hold: at most a 130 rpm crank's J_eff dw = 0.49 N·m·s ("The stop
      // torque's lower bound"), less what the first episode's 300 took out, plus the exit's I.
      const double crank_max = 0.49 / p.dt_s;
      EXPECT_GE(brake_sum + 1e-9, std::min(crank_max, crank_max - (t_stop_w - pending) + exit_sum))
          << "covers what a 130 rpm crank can hold";
      EXPECT_FALSE(t.stop.back());  // spent within the episode
    }
  }
}

// GIVEN a normal ride, a safe episode without an estimate (cap 0 once the brake is spent) and a
// ride of n ticks from that base cap 0 (caps j step: I = step n (n + 1) / 2, which reaches
// T_stop W = 600 N·m·ticks first at n = 141: 600.66; n = 140 gives 592.2) WHEN safe mode follows
// at 20 km/h THEN n = 141 gets exactly W ticks of T_stop (the impulse saturated again: a normal
// ride's window), n = 140 gets floor(592.2 / 3) = 197 ticks of T_stop and one of 1.2 N·m, then
// both the safe cap c (both cores). Fails too if the impulse stopped accumulating out of safe mode
// (the constructor pre-loads T_stop W, so tests starting from it would not see that)
TEST_F(CvtLimiterFlapTest, ARideRearnsTheFullWindowOnlyAfterEnoughTicks) {
  const double v = 20.0 / 3.6;
  const double t_stop = p.mg1_safe_stop_torque_nm;
  const double t_stop_w = t_stop * stop_ticks();
  for (const int n : {141, 140}) {
    const double nd = static_cast<double>(n);
    const double impulse = std::min(t_stop_w, rise_step() * nd * (nd + 1.0) / 2.0);
    const int full = static_cast<int>(std::floor(impulse / t_stop));
    const double rest = impulse - full * t_stop;
    std::vector<Tick> ticks(300, Tick{v, false});
    for (int k = 0; k < stop_ticks() + 200; ++k) ticks.push_back(Tick{v, true, false});
    for (int k = 0; k < n; ++k) ticks.push_back(Tick{v, false});
    const std::size_t entry = ticks.size();
    for (int k = 0; k < stop_ticks() + 50; ++k) ticks.push_back(Tick{v, true});
    for (const bool fixed_core : {false, true}) {
      const Trace t = fixed_core ? run_fixed(ticks) : run_float(ticks);
      const double tol = fixed_core ? fixed_cap_tol() : 1e-12;
      ASSERT_EQ(t.cap[entry - static_cast<std::size_t>(n) - 1],
                0.0);  // the base the ride starts from
      for (int k = 0; k < stop_ticks() + 50; ++k) {
        const std::size_t i = entry + static_cast<std::size_t>(k);
        if (k < full) {
          ASSERT_EQ(t.cap[i], t_stop) << n << " tick " << k;
          ASSERT_TRUE(t.stop[i]) << k;
        } else if (k == full && rest > 0.0) {
          // the remainder; fixed: R is the exact sum of j step words, so the step word's error
          // summed over the ride's ticks
          ASSERT_NEAR(t.cap[i], rest,
                      fixed_core ? nd * (nd + 1.0) / 2.0 * step_error() + 1e-9 : 1e-9)
              << n;
        } else {
          ASSERT_NEAR(t.cap[i], power_cap(v), tol) << n << " tick " << k;
          ASSERT_FALSE(t.stop[i]) << k;
        }
      }
    }
    EXPECT_EQ(full, n == 141 ? stop_ticks() : 197);
  }
}

// GIVEN safe mode at 20 km/h until the normal ride's brake is spent, then 12 s of 2:1 flapping
// (two ticks out, one safe) and safe mode held WHEN both cores run it THEN the merged brake has
// climbed to its saturation and outlasts W at a low level, the sum merge's second cost: each exit
// (caps c + step, c + 2 step) adds I = 2c + 3 step = 0.396 N·m·ticks and its safe tick spends
// L = c + 2 step = 0.228, net +0.168 per 3 ticks, so R saturates at T_stop W after ~3,570 cycles
// (< 4,000) and the held safe mode gets R = T_stop W - L in torques <= L: ceil((600 - L) / L) =
// 2,632 ticks (53 W at 20 km/h instead of 25 W), then c
TEST_F(CvtLimiterFlapTest, TwoToOneFlappingSaturatesAMergedBrakeAtALowLevel) {
  const double v = 20.0 / 3.6;
  const double c = power_cap(v);
  const double level = c + 2.0 * rise_step();
  const double t_stop_w = p.mg1_safe_stop_torque_nm * stop_ticks();
  const double rest = t_stop_w - level;
  const auto brake_ticks = static_cast<std::size_t>(std::ceil(rest / level));
  ASSERT_EQ(brake_ticks, 2632u);  // 599.772 / 0.2279 = 2631.7
  std::vector<Tick> ticks(100, Tick{v, false});
  for (int k = 0; k < 2 * stop_ticks(); ++k) ticks.push_back(Tick{v, true});
  for (int k = 0; k < 12000; ++k) ticks.push_back(Tick{v, k % 3 == 2});
  const std::size_t hold = ticks.size();
  for (int k = 0; k < 4000; ++k) ticks.push_back(Tick{v, true});
  for (const bool fixed_core : {false, true}) {
    const Trace t = fixed_core ? run_fixed(ticks) : run_float(ticks);
    // The fixed level: c and two step words (fixed_cap_tol has one step error).
    const double tol = fixed_core ? fixed_cap_tol() + step_error() : 1e-12;
    double sum = 0.0;
    for (std::size_t i = hold; i < ticks.size(); ++i) {
      ASSERT_LE(t.brake[i], level + tol) << i;
      ASSERT_EQ(t.stop[i], i < hold + brake_ticks)
          << i - hold << (fixed_core ? " fixed" : " float");
      sum += t.brake[i];
    }
    // Fixed: R = T_stop W - L exactly in its words, so the sum is off by its level's error only.
    EXPECT_NEAR(sum, rest, fixed_core ? tol : 1e-9) << (fixed_core ? "fixed" : "float");
    EXPECT_NEAR(t.cap.back(), c, fixed_core ? fixed_cap_tol() : 1e-12);
    const Energy e = energy(ticks, t, hold - 1000, hold + 2000, fixed_core ? fixed_cap_tol() : 0.0);
    EXPECT_LE(e.e_j, e.bound_j);
  }
}

// GIVEN 40 s of random force_safe patterns (seeded: safe and normal runs of 1..60 ticks, 1:1
// and 1:3 flapping bursts, long episodes), speeds 0..34 km/h, the estimate sometimes invalid or
// its wheel speed NaN WHEN both cores run them THEN every cap is finite and in [0, T_max], and in
// every second the drive energy the cap permits is within the derived bound (the fixed twin's
// with its safe cap's error per safe tick: its own brake arithmetic is exact)
TEST_F(CvtLimiterFlapTest, RandomForceSafePatternsStayBoundedAndWithinThePowerBound) {
  std::mt19937_64 rng(23);
  std::vector<Tick> ticks;
  double v = 20.0 / 3.6;
  while (ticks.size() < 40000) {
    if (rng() % 4 == 0) v = static_cast<double>(rng() % 3400) / 360.0;
    const std::uint64_t kind = rng() % 6;
    const int len = 1 + static_cast<int>(rng() % 60);
    for (int k = 0; k < len; ++k) {
      Tick t{v, false};
      if (kind == 0) t.safe = true;
      if (kind == 2) t.safe = k % 2 == 0;
      if (kind == 3) t.safe = k % 4 != 0;
      if (kind == 4) t.safe = k % 4 == 0;
      if (kind == 5) {
        t.safe = true;
        t.valid = rng() % 3 != 0;
      }
      t.nan = rng() % 97 == 0;
      ticks.push_back(t);
    }
  }
  ticks.resize(40000);
  for (const bool fixed_core : {false, true}) {
    const Trace t = fixed_core ? run_fixed(ticks) : run_float(ticks);
    for (std::size_t k = 0; k < ticks.size(); ++k) {
      ASSERT_TRUE(std::isfinite(t.cap[k])) << k;
      ASSERT_GE(t.cap[k], 0.0) << k;
      ASSERT_LE(t.cap[k], p.mg1_max_torque_nm) << k;
    }
    double worst = 0.0;
    for (std::size_t from = 0; from < ticks.size(); from += 1000) {
      const Energy e = energy(ticks, t, from, from + 1000, fixed_core ? fixed_cap_tol() : 0.0);
      ASSERT_LE(e.e_j, e.bound_j) << "second " << from / 1000 << (fixed_core ? " fixed" : " float");
      worst = std::max(worst, e.e_j / e.bound_j);
    }
    std::printf("%s, random force_safe patterns: worst energy / bound over a second %.2f\n",
                fixed_core ? "fixed" : "float", worst);
  }
}

}  // namespace
}  // namespace ebike::cvt
