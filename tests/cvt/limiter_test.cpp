// Unit tests of the float CVT safety limiter (ebike/cvt/limiter.hpp). Expected values come from
// the rules (EN 15194 cut-off and power, seed 002 sec. 2.1.2 Willis for the freewheel speed) and
// the parameters, computed here independently of the limiter's precomputed steps.
#include "ebike/cvt/limiter.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <iterator>
#include <limits>
#include <random>

namespace ebike::cvt {
namespace {

class CvtLimiterTest : public ::testing::Test {
 protected:
  CvtLimiterParams p{};
  const DrivetrainParams& d = p.drivetrain;

  // A valid Estimate at bike speed v (wheel = v / r).
  Estimate at(double v_mps) const {
    Estimate e{};
    e.valid = true;
    e.mode = EstimatorMode::kSine;
    e.bike_speed_mps = v_mps;
    e.wheel_speed_rad_s = v_mps / d.wheel_radius_m;
    e.crank_speed_rad_s = 7.0;
    return e;
  }
  CvtLimiterInput in(double v_mps, double mg1, double mg2, std::uint8_t level = 3) const {
    CvtLimiterInput i{};
    i.command = Command{mg1, mg2};
    i.estimate = at(v_mps);
    i.assist_level = level;
    return i;
  }
  // Willis with the crank still (seed 002 sec. 2.1.2): rho K_ms w_mg1 = (1 + rho) w_wheel.
  double freewheel(double wheel_rad_s) const {
    return (1.0 + d.rho) * wheel_rad_s / (d.rho * d.k_mg1_sun);
  }
  static Command run(CvtLimiter& l, const CvtLimiterInput& i, int n) {
    Command c{};
    for (int k = 0; k < n; ++k) c = l.step(i);
    return c;
  }
  // Per-tick steps from the rates (ticks of 1 ms).
  double mg2_step() const { return p.mg2_max_rate_nm_s * p.dt_s; }
  double mg1_step() const { return p.mg1_max_accel_rad_s2 * p.dt_s; }
  static void expect_bounded(const Command& c, const CvtLimiterParams& p) {
    ASSERT_TRUE(std::isfinite(c.mg1_speed_target_rad_s));
    ASSERT_TRUE(std::isfinite(c.mg2_torque_target_nm));
    ASSERT_TRUE(std::isfinite(c.mg1_torque_limit_nm));
    ASSERT_LE(std::fabs(c.mg1_speed_target_rad_s), p.mg1_max_speed_rad_s);
    ASSERT_LE(std::fabs(c.mg2_torque_target_nm), p.mg2_max_torque_nm);
    ASSERT_GE(c.mg1_torque_limit_nm, 0.0);
    ASSERT_LE(c.mg1_torque_limit_nm, p.mg1_max_torque_nm);
  }
  // The safe-mode MG1 torque cap from its derivation (docs/cvt-control.md): the gear set puts
  // (1 + rho) / (rho K_ms) T_mg1 on the wheel, so the drive power is T |w_fw|; P_safe / |w_fw|
  // bounds it, within [0, max], raised to the stop torque during the stop window.
  double safe_cap(double wheel_rad_s, bool stop_window) const {
    const double w_fw = std::fabs(freewheel(wheel_rad_s));
    double cap = w_fw > 0.0 ? std::min(p.mg1_max_torque_nm, p.safe_drive_power_w / w_fw)
                            : p.mg1_max_torque_nm;
    if (stop_window) cap = std::max(cap, p.mg1_safe_stop_torque_nm);
    return std::min(cap, p.mg1_max_torque_nm);
  }
  int stop_ticks() const { return static_cast<int>(std::llround(p.safe_stop_time_s / p.dt_s)); }
};

// GIVEN the defaults WHEN the limiter is built THEN the slews are the documented rates: MG2 40 N·m
// in 20 ms, MG1 from -max to +max in safe_stop_time_s, and MG1's bound is the law's 95 % of 4000 rpm
TEST_F(CvtLimiterTest, DefaultsAreTheDocumentedDerivations) {
  EXPECT_DOUBLE_EQ(p.mg2_max_rate_nm_s * 0.020, p.mg2_max_torque_nm);
  EXPECT_NEAR(p.mg1_max_accel_rad_s2 * p.safe_stop_time_s, 2.0 * p.mg1_max_speed_rad_s, 1e-9);
  EXPECT_NEAR(p.mg1_max_speed_rad_s, 0.95 * 4000.0 * 2.0 * 3.14159265358979323846 / 60.0, 1e-9);
  EXPECT_NEAR(p.assist_cutoff_speed_mps, 6.944444, 1e-6);
  CvtLimiter l(p);
  EXPECT_FALSE(l.latched());
}

// GIVEN a request of 30 N·m at 2 m/s WHEN it is applied from zero THEN MG2 rises by exactly one
// slew step per tick until it reaches the request, and falls the same way on a request of 0
TEST_F(CvtLimiterTest, Mg2IsSlewLimitedBothWays) {
  CvtLimiter l(p);
  const int ticks_up = static_cast<int>(std::ceil(30.0 / mg2_step()));
  for (int k = 1; k <= ticks_up; ++k) {
    const Command c = l.step(in(2.0, 0.0, 30.0));
    EXPECT_NEAR(c.mg2_torque_target_nm, std::min(30.0, k * mg2_step()), 1e-9) << k;
    EXPECT_EQ(l.status().rate_limited, k * mg2_step() < 30.0 - 1e-9) << k;
  }
  const Command down = l.step(in(2.0, 0.0, 0.0));
  EXPECT_NEAR(down.mg2_torque_target_nm, 30.0 - mg2_step(), 1e-9);
}

// GIVEN MG2 at 30 N·m WHEN the level goes to 0, or the brake is pulled THEN MG2 is 0 on that very
// tick (no slew) and MG1 is untouched; after the brake is released MG2 ramps again from 0
TEST_F(CvtLimiterTest, LevelZeroAndBrakeCutAtOnce) {
  CvtLimiter l(p);
  run(l, in(2.0, 100.0, 30.0), 200);
  CvtLimiterInput off = in(2.0, 100.0, 30.0, 0);
  Command c = l.step(off);
  EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
  EXPECT_NEAR(c.mg1_speed_target_rad_s, 100.0, 1e-12);
  EXPECT_TRUE(l.status().fault_bits & kCvtLimAssistOff);

  run(l, in(2.0, 100.0, 30.0), 200);
  CvtLimiterInput brake = in(2.0, 100.0, 30.0);
  brake.brake = true;
  c = l.step(brake);
  EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
  EXPECT_TRUE(l.status().fault_bits & kCvtLimBrake);
  EXPECT_FALSE(l.latched());
  c = l.step(in(2.0, 100.0, 30.0));
  EXPECT_NEAR(c.mg2_torque_target_nm, mg2_step(), 1e-12);
}

// GIVEN a full request and no power limit (P raised) WHEN the speed crosses the fade band THEN the
// bound is max x (v_cut - v) / band inside it, max below it, and 0 at and above the cut-off
// (both signs of torque)
TEST_F(CvtLimiterTest, SpeedFadeAndCutOff) {
  p.mg2_max_power_w = 1e5;
  p.mg2_max_rate_nm_s = 1e6;  // one tick reaches any request: only the envelope acts
  const double vc = 25.0 / 3.6;
  const double band = 2.0 / 3.6;
  for (const double v : {vc - 2.0 * band, vc - band, vc - 0.75 * band, vc - 0.5 * band,
                         vc - 0.1 * band, vc, vc + 0.01, 12.0}) {
    for (const double req : {40.0, -40.0}) {
      CvtLimiter l(p);
      const Command c = l.step(in(v, 0.0, req));
      const double fade = std::clamp((vc - v) / band, 0.0, 1.0);
      EXPECT_NEAR(c.mg2_torque_target_nm, req * fade, 1e-9) << v;
      EXPECT_EQ(l.status().speed_cut, fade < 1.0) << v;
      if (fade == 0.0) {
        EXPECT_TRUE(l.status().fault_bits & kCvtLimOverSpeed);
      }
    }
  }
}

// GIVEN an Estimate whose bike speed lags the wheel (bike 3 m/s, wheel at 7.5 m/s) WHEN a full
// request comes THEN the cut-off acts on the faster of the two: MG2 = 0
TEST_F(CvtLimiterTest, CutOffUsesTheFasterSpeed) {
  p.mg2_max_rate_nm_s = 1e6;  // 40 N·m in one tick: without the cut-off MG2 would be 40 at once
  p.mg2_max_power_w = 1e5;
  CvtLimiter l(p);
  CvtLimiterInput i = in(3.0, 0.0, 40.0);
  EXPECT_EQ(CvtLimiter(p).step(i).mg2_torque_target_nm, 40.0);
  i.estimate.wheel_speed_rad_s = 7.5 / d.wheel_radius_m;
  EXPECT_EQ(l.step(i).mg2_torque_target_nm, 0.0);
}

// GIVEN 5 m/s (wheel 14.29 rad/s) WHEN MG2 is asked for +40 N·m THEN it gets P / w so that the
// drive power is exactly 250 W; WHEN asked for -40 N·m (regeneration) THEN it gets -40: only the
// torque bound applies
TEST_F(CvtLimiterTest, DrivePowerBoundedRegenerationNot) {
  const double v = 5.0;
  const double w = v / d.wheel_radius_m;
  CvtLimiter l(p);
  const Command c = run(l, in(v, 0.0, 40.0), 100);
  EXPECT_NEAR(c.mg2_torque_target_nm * w, p.mg2_max_power_w, 1e-9);
  EXPECT_TRUE(l.status().power_limited);
  CvtLimiter r(p);
  const Command g = run(r, in(v, 0.0, -40.0), 100);
  EXPECT_DOUBLE_EQ(g.mg2_torque_target_nm, -40.0);
  EXPECT_FALSE(r.status().power_limited);
  // Rolling backwards, a positive torque brakes the roll: not drive power either.
  CvtLimiter b(p);
  const Command back = run(b, in(-5.0, 0.0, 40.0), 100);
  EXPECT_DOUBLE_EQ(back.mg2_torque_target_nm, 40.0);
}

// GIVEN requests above the bounds but within the fault range (1.5 x) WHEN applied THEN MG2 and MG1
// are clamped to +-max (MG1 flagged) and nothing latches
TEST_F(CvtLimiterTest, CommandsClampedToBounds) {
  p.mg2_max_power_w = 1e5;
  CvtLimiter big(p);
  const double mg1 = 1.5 * p.mg1_max_speed_rad_s;
  const Command c = run(big, in(1.0, mg1, 1.5 * p.mg2_max_torque_nm), 400);
  EXPECT_DOUBLE_EQ(c.mg2_torque_target_nm, p.mg2_max_torque_nm);
  EXPECT_DOUBLE_EQ(c.mg1_speed_target_rad_s, p.mg1_max_speed_rad_s);
  EXPECT_TRUE(big.status().fault_bits & kCvtLimMg1Clamped);
  EXPECT_FALSE(big.latched());
  const Command n = run(big, in(1.0, -mg1, -1.5 * p.mg2_max_torque_nm), 400);
  EXPECT_DOUBLE_EQ(n.mg2_torque_target_nm, -p.mg2_max_torque_nm);
  EXPECT_DOUBLE_EQ(n.mg1_speed_target_rad_s, -p.mg1_max_speed_rad_s);
}

// GIVEN MG1 at 0 WHEN the law jumps to 300 rad/s THEN the target moves by one slew step per tick
// (mg1_max_accel_rad_s2 x dt) and reaches 300 after ceil(300 / step) ticks
TEST_F(CvtLimiterTest, Mg1SlewLimited) {
  CvtLimiter l(p);
  const int n = static_cast<int>(std::ceil(300.0 / mg1_step()));
  for (int k = 1; k <= n; ++k) {
    const Command c = l.step(in(2.0, 300.0, 0.0));
    EXPECT_NEAR(c.mg1_speed_target_rad_s, std::min(300.0, k * mg1_step()), 1e-9) << k;
  }
}

// GIVEN a running limiter WHEN the MG1 target or the MG2 torque is NaN, +-inf, or beyond twice its
// bound THEN the fault latches (safe mode, MG2 0) and stays latched on good commands until reset()
TEST_F(CvtLimiterTest, BadCommandLatchesUntilReset) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const double bad : {nan, inf, -inf, 1e300, 2.01 * p.mg1_max_speed_rad_s}) {
    for (int which = 0; which < 2; ++which) {
      CvtLimiter l(p);
      run(l, in(2.0, 50.0, 20.0), 50);
      CvtLimiterInput i = in(2.0, 50.0, 20.0);
      if (which == 0) i.command.mg1_speed_target_rad_s = bad;
      if (which == 1) i.command.mg2_torque_target_nm = bad;
      Command c = l.step(i);
      expect_bounded(c, p);
      EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
      EXPECT_TRUE(l.latched());
      EXPECT_TRUE(l.status().safe_mode);
      EXPECT_TRUE(l.status().fault_bits &
                  (which == 0 ? kCvtLimBadMg1Command : kCvtLimBadMg2Command));
      c = run(l, in(2.0, 50.0, 20.0), 100);
      EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
      EXPECT_TRUE(l.status().safe_mode);
      l.reset();
      EXPECT_FALSE(l.latched());
      c = l.step(in(2.0, 50.0, 20.0));
      EXPECT_FALSE(l.status().safe_mode);
      EXPECT_NEAR(c.mg2_torque_target_nm, mg2_step(), 1e-12);  // restarts from 0
    }
  }
  // Just inside the fault range: clamped, not latched.
  CvtLimiter ok(p);
  ok.step(in(2.0, 1.99 * p.mg1_max_speed_rad_s, 1.99 * p.mg2_max_torque_nm));
  EXPECT_FALSE(ok.latched());
}

// GIVEN MG1 at -max and a wheel speed whose freewheel MG1 speed is +max (the largest gap there is)
// WHEN safe mode is forced THEN MG2 is 0 at once and the MG1 target reaches the freewheel speed
// (1 + rho) / (rho K_ms) w_wheel within safe_stop_time_s and stays there
TEST_F(CvtLimiterTest, SafeModeReachesFreewheelWithinStopTime) {
  const double w = p.mg1_max_speed_rad_s * d.rho * d.k_mg1_sun / (1.0 + d.rho);
  const double v = w * d.wheel_radius_m;
  CvtLimiter l(p);
  const int ticks = stop_ticks();
  CvtLimiterInput i = in(v, -p.mg1_max_speed_rad_s, 30.0);
  run(l, i, ticks);  // the normal slew takes MG1 from 0 to -max in ticks / 2
  ASSERT_EQ(l.output().mg1_speed_target_rad_s, -p.mg1_max_speed_rad_s);
  i.force_safe = true;
  Command c = l.step(i);
  EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
  EXPECT_TRUE(l.status().safe_mode);
  EXPECT_TRUE(l.status().fault_bits & kCvtLimForcedSafe);
  EXPECT_FALSE(l.latched());
  c = run(l, i, ticks - 1);
  EXPECT_NEAR(c.mg1_speed_target_rad_s, freewheel(w), 1e-9);
  EXPECT_NEAR(l.status().freewheel_mg1_rad_s, freewheel(w), 1e-9);
  // Then it follows the wheel: 5 m/s -> the freewheel speed of 5 m/s.
  i.estimate = at(5.0);
  c = run(l, i, ticks);
  EXPECT_NEAR(c.mg1_speed_target_rad_s, freewheel(5.0 / d.wheel_radius_m), 1e-9);
  // Beyond the speed where MG1 can hold the crank (w > max rho K_ms / (1 + rho)): the bound.
  i.estimate = at(20.0);
  c = run(l, i, ticks);
  EXPECT_DOUBLE_EQ(c.mg1_speed_target_rad_s, p.mg1_max_speed_rad_s);
}

// GIVEN safe mode with MG1 at 120 rad/s WHEN the Estimate becomes invalid THEN the MG1 target is
// held; WHEN safe mode is released THEN MG1 slews back to the law's command and MG2 ramps from 0
TEST_F(CvtLimiterTest, SafeModeHoldsOnInvalidEstimateAndReleases) {
  CvtLimiter l(p);
  CvtLimiterInput i = in(120.0 * d.rho * d.k_mg1_sun / (1.0 + d.rho) * d.wheel_radius_m, 0.0, 10.0);
  i.force_safe = true;
  run(l, i, 300);
  ASSERT_NEAR(l.output().mg1_speed_target_rad_s, 120.0, 1e-9);
  i.estimate.valid = false;
  Command c = run(l, i, 100);
  EXPECT_DOUBLE_EQ(c.mg1_speed_target_rad_s, 120.0);
  i.estimate.valid = true;
  i.estimate.bike_speed_mps = std::numeric_limits<double>::quiet_NaN();
  c = run(l, i, 100);
  EXPECT_DOUBLE_EQ(c.mg1_speed_target_rad_s, 120.0);
  CvtLimiterInput normal = in(2.0, 100.0, 10.0);
  c = l.step(normal);
  EXPECT_FALSE(l.status().safe_mode);
  EXPECT_NEAR(c.mg1_speed_target_rad_s, 120.0 - mg1_step(), 1e-9);
  EXPECT_NEAR(c.mg2_torque_target_nm, mg2_step(), 1e-12);
}

// GIVEN an invalid or implausible Estimate (valid false, |v| > 30 m/s, |w| > 100 rad/s) WHEN a
// support request comes THEN MG2 is 0 (the cut-off cannot be checked), MG1 follows the law, and
// nothing latches
TEST_F(CvtLimiterTest, InvalidEstimateZeroesMg2WithoutLatch) {
  for (int which = 0; which < 3; ++which) {
    CvtLimiter l(p);
    CvtLimiterInput i = in(2.0, 10.0, 20.0);
    if (which == 0) i.estimate.valid = false;
    if (which == 1) i.estimate.bike_speed_mps = 31.0;
    if (which == 2) i.estimate.wheel_speed_rad_s = 101.0;
    const Command c = run(l, i, 20);
    EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
    EXPECT_DOUBLE_EQ(c.mg1_speed_target_rad_s, 10.0);
    EXPECT_FALSE(l.latched());
    EXPECT_FALSE(l.status().estimate_ok);
  }
}

// GIVEN every field of the input in turn set to NaN, +-inf and +-1e300 WHEN stepped THEN the output
// is finite and bounded, a bad command field latches, a bad speed field zeroes MG2
TEST_F(CvtLimiterTest, NonFiniteAndHugeInEveryFieldBounded) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  double Estimate::*fields[] = {&Estimate::cyclist_torque_nm, &Estimate::cyclist_offset_nm,
                                &Estimate::cyclist_max_nm,    &Estimate::cyclist_phase_rad,
                                &Estimate::crank_angle_rad,   &Estimate::crank_speed_rad_s,
                                &Estimate::wheel_speed_rad_s, &Estimate::bike_speed_mps,
                                &Estimate::mg1_speed_rad_s,   &Estimate::gradient_rad};
  for (const double bad : {nan, inf, -inf, 1e300, -1e300}) {
    for (std::size_t f = 0; f < std::size(fields) + 2; ++f) {
      CvtLimiter l(p);
      run(l, in(3.0, 80.0, 20.0), 50);
      CvtLimiterInput i = in(3.0, 80.0, 20.0);
      if (f < std::size(fields)) i.estimate.*fields[f] = bad;
      if (f == std::size(fields)) i.command.mg1_speed_target_rad_s = bad;
      if (f == std::size(fields) + 1) i.command.mg2_torque_target_nm = bad;
      for (int k = 0; k < 10; ++k) expect_bounded(l.step(i), p);
      const bool speed_field = f == 6 || f == 7;
      const bool command_field = f >= std::size(fields);
      EXPECT_EQ(l.latched(), command_field) << f << " " << bad;
      if (speed_field || command_field) {
        EXPECT_EQ(l.output().mg2_torque_target_nm, 0.0) << f;
      }
    }
  }
}

// GIVEN 200,000 random inputs (commands and speeds over +-3x their ranges, random flags) WHEN
// stepped THEN every output is finite and within its bounds
TEST_F(CvtLimiterTest, RandomInputsBounded) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  CvtLimiter l(p);
  for (int k = 0; k < 200000; ++k) {
    CvtLimiterInput i =
        in(30.0 * u(rng), 3.0 * p.mg1_max_speed_rad_s * u(rng), 3.0 * p.mg2_max_torque_nm * u(rng),
           static_cast<std::uint8_t>(rng() % 6));
    i.estimate.wheel_speed_rad_s = 150.0 * u(rng);
    i.estimate.valid = rng() % 8 != 0;
    i.brake = rng() % 16 == 0;
    i.force_safe = rng() % 64 == 0;
    expect_bounded(l.step(i), p);
    if (k % 1000 == 0) l.reset();
  }
}

// GIVEN invalid parameters (NaN, zero or negative limits, fade band >= cut-off) WHEN the limiter is
// built THEN it is in permanent safe mode: zero output, kCvtLimBadConfig, not cleared by reset()
TEST_F(CvtLimiterTest, BadConfigIsPermanentZero) {
  for (int which = 0; which < 7; ++which) {
    CvtLimiterParams q{};
    if (which == 4) q.mg1_max_torque_nm = 0.0;
    if (which == 5) q.safe_drive_power_w = std::numeric_limits<double>::infinity();
    if (which == 6) q.mg1_safe_stop_torque_nm = -1.0;
    if (which == 0) q.mg2_max_power_w = std::numeric_limits<double>::quiet_NaN();
    if (which == 1) q.mg1_max_speed_rad_s = 0.0;
    if (which == 2) q.cutoff_fade_mps = q.assist_cutoff_speed_mps;
    if (which == 3) q.safe_stop_time_s = -1.0;
    CvtLimiter l(q);
    EXPECT_TRUE(l.latched());
    EXPECT_EQ(l.output().mg1_torque_limit_nm, 0.0);
    l.reset();
    const Command c = run(l, in(2.0, 100.0, 10.0), 10);
    EXPECT_EQ(c.mg1_speed_target_rad_s, 0.0);
    EXPECT_EQ(c.mg2_torque_target_nm, 0.0);
    EXPECT_EQ(c.mg1_torque_limit_nm, 0.0);  // MG1 free: no drive at all
    EXPECT_TRUE(l.status().fault_bits & kCvtLimBadConfig);
  }
}

// --- The MG1 torque cap (Command::mg1_torque_limit_nm) -----------------------------------------

// GIVEN normal mode at several speeds WHEN a law writes its own cap (0.5, 0, NaN, 1e300) THEN the
// limiter ignores it, sends mg1_max_torque_nm (the plant's stall torque: no cap), and nothing latches
TEST_F(CvtLimiterTest, NormalModeCapIsTheMotorsMaximum) {
  EXPECT_EQ(p.mg1_max_torque_nm, 12.0);
  for (const double law_cap : {0.5, 0.0, std::numeric_limits<double>::quiet_NaN(), 1e300}) {
    for (const double v : {0.0, 2.0, 5.56, 9.0}) {
      CvtLimiter l(p);
      CvtLimiterInput i = in(v, 150.0, 10.0);
      i.command.mg1_torque_limit_nm = law_cap;
      for (int k = 0; k < 5; ++k) {
        const Command c = l.step(i);
        EXPECT_EQ(c.mg1_torque_limit_nm, p.mg1_max_torque_nm) << v;
        EXPECT_EQ(l.status().mg1_torque_cap_nm, p.mg1_max_torque_nm);
        EXPECT_FALSE(l.status().fault_bits & kCvtLimMg1TorqueCap);
      }
      EXPECT_FALSE(l.latched());
    }
  }
}

// GIVEN safe mode forced at wheel speeds from 0 to beyond 34 km/h WHEN it runs THEN the cap drops on
// the first safe tick to the stop window's min(max, max(T_stop, P / |w_fw|)) for exactly
// safe_stop_time_s, then to min(max, P / |w_fw|): cap x |w_fw| = 25 W wherever P / |w_fw| < max,
// the full torque at standstill (no wheel speed: no drive power)
TEST_F(CvtLimiterTest, SafeModeCapStopWindowThenDrivePowerBound) {
  const int window = stop_ticks();
  ASSERT_EQ(window, 200);
  for (const double v : {0.0, 0.05, 0.1, 1.0, 3.0, 20.0 / 3.6, 34.0 / 3.6, 12.0, -5.0}) {
    const double w = v / d.wheel_radius_m;
    CvtLimiter l(p);
    CvtLimiterInput i = in(v, 100.0, 0.0);
    run(l, i, 10);
    i.force_safe = true;
    for (int k = 0; k < window + 50; ++k) {
      const Command c = l.step(i);
      const double expected = safe_cap(w, k < window);
      ASSERT_NEAR(c.mg1_torque_limit_nm, expected, 1e-12) << v << " " << k;
      ASSERT_EQ(l.status().mg1_torque_cap_nm, c.mg1_torque_limit_nm);
    }
    const double w_fw = std::fabs(freewheel(w));
    if (w_fw * p.mg1_max_torque_nm > p.safe_drive_power_w) {
      EXPECT_NEAR(l.output().mg1_torque_limit_nm * w_fw, p.safe_drive_power_w, 1e-9) << v;
      EXPECT_TRUE(l.status().fault_bits & kCvtLimMg1TorqueCap);
    } else {
      EXPECT_EQ(l.output().mg1_torque_limit_nm, p.mg1_max_torque_nm) << v;
    }
  }
  // 20 km/h: 25 W / (14.6 x 15.87 rad/s) = 0.108 N·m.
  CvtLimiter l(p);
  CvtLimiterInput i = in(20.0 / 3.6, 0.0, 0.0);
  i.force_safe = true;
  const Command c = run(l, i, window + 1);
  EXPECT_NEAR(c.mg1_torque_limit_nm, 0.1078, 1e-4);
}

// GIVEN safe mode with an invalid, NaN, +-inf or huge wheel speed WHEN it runs THEN the cap is
// finite: the stop torque during the window (MG1 holds its target), then 0 (MG1 free: without a
// wheel speed no drive power can be bounded)
TEST_F(CvtLimiterTest, SafeModeCapWithoutPlausibleEstimateFreesMg1) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const double bad : {nan, inf, -inf, 1e300, 101.0}) {
    for (const bool invalid_flag : {false, true}) {
      CvtLimiter l(p);
      CvtLimiterInput i = in(3.0, 100.0, 0.0);
      i.force_safe = true;
      i.estimate.wheel_speed_rad_s = bad;
      i.estimate.valid = !invalid_flag;
      for (int k = 0; k < stop_ticks() + 10; ++k) {
        const Command c = l.step(i);
        expect_bounded(c, p);
        const double expected = k < stop_ticks() ? p.mg1_safe_stop_torque_nm : 0.0;
        ASSERT_EQ(c.mg1_torque_limit_nm, expected) << bad << " " << k;
      }
    }
  }
}

// GIVEN safe mode at 20 km/h long enough for the cap to reach 25 W / |w_fw| WHEN safe mode ends THEN
// the cap rises by exactly max x dt / safe_stop_time_s per tick (no step to the full torque) and
// reaches max; WHEN safe mode starts again THEN the stop window is granted again: the exit's
// peak is T_max and its impulse (the rise and 2 ticks at 12 N·m, > T_stop W) is a full window
TEST_F(CvtLimiterTest, CapRisesAtItsSlewAndTheWindowRearms) {
  const double v = 20.0 / 3.6;
  const double w = v / d.wheel_radius_m;
  CvtLimiter l(p);
  CvtLimiterInput i = in(v, 200.0, 0.0);
  i.force_safe = true;
  run(l, i, stop_ticks() + 5);
  const double low = safe_cap(w, false);
  ASSERT_NEAR(l.output().mg1_torque_limit_nm, low, 1e-12);
  i.force_safe = false;
  const double step = p.mg1_max_torque_nm * p.dt_s / p.safe_stop_time_s;
  const int rise = static_cast<int>(std::ceil((p.mg1_max_torque_nm - low) / step));
  for (int k = 1; k <= rise + 2; ++k) {
    const Command c = l.step(i);
    ASSERT_NEAR(c.mg1_torque_limit_nm, std::min(p.mg1_max_torque_nm, low + k * step), 1e-9) << k;
  }
  i.force_safe = true;
  EXPECT_EQ(l.step(i).mg1_torque_limit_nm, safe_cap(w, true));
}

}  // namespace
}  // namespace ebike::cvt
