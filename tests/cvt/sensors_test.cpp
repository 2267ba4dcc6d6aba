// ebike/cvt/sensors.hpp: angle quantisation (the seed's uniform-error variances), noise
// statistics above and below 10 rpm, determinism of the seeded noise, the MG2-absent
// variant, and no NaN out whatever comes in.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "ebike/cvt/sensors.hpp"

namespace ebike::cvt {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kDt = 1.0e-3;

class SensorsTest : public ::testing::Test {
 protected:
  // Wrapped difference in (-pi, pi].
  static double angle_error(double measured, double truth) {
    double e = std::fmod(measured - truth, kTwoPi);
    if (e > std::numbers::pi) e -= kTwoPi;
    if (e <= -std::numbers::pi) e += kTwoPi;
    return e;
  }
  // Variance of the quantisation error over a fine sweep of true angles.
  static double quantisation_variance(int steps) {
    constexpr int kN = 200000;
    double sum2 = 0.0;
    for (int i = 0; i < kN; ++i) {
      const double a = -3.0 * kTwoPi + 7.0 * kTwoPi * (i + 0.5) / kN;
      const double e = angle_error(quantise_angle(a, steps), a);
      sum2 += e * e;
    }
    return sum2 / kN;
  }
  struct Stats {
    double mean = 0.0, var = 0.0, rms = 0.0;
  };
  // Error statistics of the MG1 speed and torque readings at a constant truth.
  static void error_stats(const SensorTruth& truth, int n, Stats& speed, Stats& torque) {
    Sensors s(SensorParams{}, 42);
    double sw = 0, sw2 = 0, st = 0, st2 = 0;
    for (int i = 0; i < n; ++i) {
      const Measurement m = s.sample(truth, kDt);
      const double ew = m.mg1_speed_rad_s - truth.mg1_speed_rad_s;
      const double et = m.mg1_torque_nm - truth.mg1_torque_nm;
      sw += ew;
      sw2 += ew * ew;
      st += et;
      st2 += et * et;
    }
    speed.mean = sw / n;
    speed.rms = std::sqrt(sw2 / n);
    speed.var = sw2 / n - speed.mean * speed.mean;
    torque.mean = st / n;
    torque.rms = std::sqrt(st2 / n);
    torque.var = st2 / n - torque.mean * torque.mean;
  }
};

// GIVEN any angle WHEN quantised THEN the reading is in [0, 2 pi), within half a step of the truth (wrapped), and at a step centre
TEST_F(SensorsTest, QuantisationBoundsAndWrap) {
  for (int steps : {48, 100}) {
    const double q = kTwoPi / steps;
    for (double a = -20.0; a < 20.0; a += 0.0123) {
      const double m = quantise_angle(a, steps);
      ASSERT_GE(m, 0.0);
      ASSERT_LT(m, kTwoPi);
      ASSERT_LE(std::fabs(angle_error(m, a)), 0.5 * q + 1e-12);
      const double k = m / q - 0.5;
      ASSERT_NEAR(k, std::round(k), 1e-9);
    }
  }
  EXPECT_TRUE(std::isfinite(quantise_angle(std::numeric_limits<double>::quiet_NaN(), 48)));
}

// GIVEN the 48-step Hall and the 100-step crank sensor WHEN the quantisation error is swept THEN its variance is step^2 / 12: the seed's 1.4e-3 and 3.3e-4 rad^2 (sec. 5.1)
TEST_F(SensorsTest, QuantisationVarianceMatchesSeed) {
  // A uniform sweep of 200000 points over whole steps reproduces q^2/12 to O(1/N^2).
  const double hall = quantisation_variance(48);
  const double crank = quantisation_variance(100);
  EXPECT_NEAR(hall, std::pow(kTwoPi / 48, 2) / 12.0, 1e-8);
  EXPECT_NEAR(crank, std::pow(kTwoPi / 100, 2) / 12.0, 1e-8);
  // The seed rounds to two digits.
  EXPECT_NEAR(hall, 1.4e-3, 0.05e-3);
  EXPECT_NEAR(crank, 3.3e-4, 0.05e-4);
}

// GIVEN MG1 well above 10 rpm WHEN 20000 readings are taken THEN speed and torque errors are zero-mean with the seed's variances 0.1 and 0.001
TEST_F(SensorsTest, NoiseVarianceAboveLowSpeed) {
  SensorTruth t;
  t.mg1_speed_rad_s = 100.0;
  t.mg1_torque_nm = 3.0;
  Stats w, q;
  constexpr int kN = 20000;
  error_stats(t, kN, w, q);
  // Sample variance of N Gaussian draws has relative sd sqrt(2/N) = 1 %: 5 sd = 5 %.
  EXPECT_NEAR(w.var, 0.1, 0.05 * 0.1);
  EXPECT_NEAR(q.var, 0.001, 0.05 * 0.001);
  // The mean has sd sigma/sqrt(N); 5 sd.
  EXPECT_NEAR(w.mean, 0.0, 5.0 * std::sqrt(0.1 / kN));
  EXPECT_NEAR(q.mean, 0.0, 5.0 * std::sqrt(0.001 / kN));
}

// GIVEN MG1 at standstill WHEN 20 s of readings are taken THEN the torque error is dominated by the low-speed bias (RMS of order its 2.3 N m sigma, far above the 0.032 N m white noise)
TEST_F(SensorsTest, PoorBelowTenRpm) {
  SensorTruth t;
  t.mg1_speed_rad_s = 0.0;
  t.mg1_torque_nm = 1.0;
  Stats w, q;
  error_stats(t, 20000, w, q);
  // 20 s is 40 correlation times: the RMS of the bias estimates its sigma to about
  // 1/sqrt(2 * 40) = 11 %; allow a factor two either way.
  EXPECT_GT(q.rms, 0.5 * 2.3);
  EXPECT_LT(q.rms, 2.0 * 2.3);
  EXPECT_GT(w.rms, 0.5 * 2.0);
}

// GIVEN two sensor sets with the same seed WHEN fed the same truth THEN their readings are bitwise identical; with another seed they differ
TEST_F(SensorsTest, DeterministicSeededNoise) {
  Sensors a(SensorParams{}, 7), b(SensorParams{}, 7), c(SensorParams{}, 8);
  SensorTruth t;
  t.mg1_speed_rad_s = 0.5;
  int differ = 0;
  for (int i = 0; i < 1000; ++i) {
    t.crank_angle_rad = 0.01 * i;
    const Measurement ma = a.sample(t, kDt), mb = b.sample(t, kDt), mc = c.sample(t, kDt);
    ASSERT_EQ(ma.mg1_speed_rad_s, mb.mg1_speed_rad_s);
    ASSERT_EQ(ma.mg1_torque_nm, mb.mg1_torque_nm);
    ASSERT_EQ(ma.mg2_torque_nm, mb.mg2_torque_nm);
    ASSERT_EQ(ma.crank_angle_rad, mb.crank_angle_rad);
    differ += ma.mg1_torque_nm != mc.mg1_torque_nm ? 1 : 0;
  }
  EXPECT_GT(differ, 990);
  a.reset(7);
  Sensors fresh(SensorParams{}, 7);
  EXPECT_EQ(a.sample(t, kDt).mg1_torque_nm, fresh.sample(t, kDt).mg1_torque_nm);
}

// GIVEN the MG2-less variant WHEN sampled THEN the MG2 reading is invalid and zero; GIVEN noise off THEN speed and torque are exact
TEST_F(SensorsTest, Mg2AbsentAndNoiseOff) {
  SensorParams p;
  p.noise = false;
  Sensors s(p, 1);
  SensorTruth t;
  t.mg1_speed_rad_s = 0.2;
  t.mg1_torque_nm = 2.5;
  t.mg2_torque_nm = 9.0;
  t.mg2_fitted = false;
  Measurement m = s.sample(t, kDt);
  EXPECT_FALSE(m.mg2_valid);
  EXPECT_EQ(m.mg2_torque_nm, 0.0);
  EXPECT_EQ(m.mg1_speed_rad_s, 0.2);
  EXPECT_EQ(m.mg1_torque_nm, 2.5);
  t.mg2_fitted = true;
  m = s.sample(t, kDt);
  EXPECT_TRUE(m.mg2_valid);
  EXPECT_EQ(m.mg2_torque_nm, 9.0);
}

// GIVEN NaN and infinite truth and noise parameters WHEN sampled THEN every reading is finite
TEST_F(SensorsTest, NoNanOnExtremeInputs) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  SensorParams p;
  p.mg1_speed_noise_rad_s = inf;
  p.low_speed_bias_time_s = nan;
  Sensors s(p, 3);
  for (double v : {nan, inf, -inf, 1e300}) {
    SensorTruth t{v, v, v, v, v, true};
    const Measurement m = s.sample(t, v);
    for (double x : {m.crank_angle_rad, m.mg1_angle_rad, m.mg1_speed_rad_s, m.mg1_torque_nm,
                     m.mg2_torque_nm, m.dt_s}) {
      EXPECT_TRUE(std::isfinite(x));
    }
  }
}

}  // namespace
}  // namespace ebike::cvt
