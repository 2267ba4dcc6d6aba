#include "ebike/sim/sensors.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace ebike::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

class SensorsTest : public ::testing::Test {};

TEST_F(SensorsTest, HoTorqueSensorQuantisesAndSaturates) {
  // GIVEN Ho's 0.7–3.3 V / 0–80 N·m sensor on a 12-bit 3.3 V ADC without noise WHEN 0, 40, 80, 120 and −10 N·m are applied THEN counts and readings follow the line, clamped
  AnalogTorqueSensorParams p = ho_torque_sensor();
  p.noise_std_v = 0.0;
  AnalogTorqueSensor s(p, 1);
  EXPECT_NEAR(s.measure(0.0), 0.0, s.lsb_nm());
  EXPECT_EQ(s.last_counts(), 869u);  // round(0.7/3.3·4095)
  const double lsb = s.lsb_nm();
  EXPECT_NEAR(lsb, 3.3 / 4095.0 / (2.6 / 80.0), 1e-12);
  EXPECT_NEAR(s.measure(40.0), 40.0, 0.5 * lsb + 1e-12);
  EXPECT_NEAR(s.measure(80.0), 80.0, 1e-9);
  EXPECT_EQ(s.last_counts(), 4095u);
  EXPECT_NEAR(s.measure(120.0), 80.0, 1e-9);  // saturated
  EXPECT_EQ(s.last_counts(), 4095u);
  EXPECT_NEAR(s.measure(-10.0), 0.0, 0.5 * lsb);  // no backward torque
  EXPECT_EQ(s.last_counts(), 869u);
  // A change smaller than half an LSB does not show.
  EXPECT_EQ(s.measure(40.0), s.measure(40.0 + 0.2 * lsb));
}

TEST_F(SensorsTest, ProductFrontEndDividesIntoTheAdcAndReadsTheSameTorque) {
  // GIVEN the product's description (5 V-supplied Ho sensor, 3.3/5 divider, 12-bit 3.3 V ADC)
  // without noise WHEN 0, 40 and 80 N·m are applied and the sensor is driven to 5 V THEN the
  // counts are volts × 0.66 × 4095/3.3 = 819/V (573, 1638, 2703), the readings follow the line
  // within half an LSB (3.3/4095/0.66/0.0325 = 0.0376 N·m), and 5 V reads full scale.
  AnalogTorqueSensorParams p = analog_torque_sensor(flt::product_torque_sensor(), 0.0);
  EXPECT_DOUBLE_EQ(p.front_end_gain, 3.3 / 5.0);
  EXPECT_DOUBLE_EQ(p.adc_max_v, 3.3);
  AnalogTorqueSensor s(p, 1);
  const double lsb = s.lsb_nm();
  EXPECT_NEAR(lsb, 5.0 / 4095.0 / (2.6 / 80.0), 1e-12);
  EXPECT_NEAR(s.measure(0.0), 0.0, 0.5 * lsb + 1e-12);
  EXPECT_EQ(s.last_counts(), 573u);  // round(0.7 · 819)
  EXPECT_NEAR(s.measure(40.0), 40.0, 0.5 * lsb + 1e-12);
  EXPECT_EQ(s.last_counts(), 1638u);  // round(2.0 · 819)
  EXPECT_NEAR(s.measure(80.0), 80.0, 0.5 * lsb + 1e-12);
  EXPECT_EQ(s.last_counts(), 2703u);  // round(3.3 · 819): room above for the short window
  // A short to the 5 V supply: offset + gain · T ≥ 5 V never happens on the line, so drive the
  // sensor model past its top with a larger gain.
  p.gain_v_per_nm = 5.0 / 80.0;
  p.offset_v = 0.0;
  AnalogTorqueSensor shorted(p, 1);
  static_cast<void>(shorted.measure(80.0));
  EXPECT_EQ(shorted.last_counts(), 4095u);
}

TEST_F(SensorsTest, HoTorqueSensorIsTheHoLabDescription) {
  // GIVEN ho_torque_sensor() WHEN compared with the description it is built from THEN it is
  // Ho's direct 12-bit 3.3 V ADC (front end 1) with 3 mV noise, as in Ho sec. 5
  const AnalogTorqueSensorParams p = ho_torque_sensor();
  const flt::TorqueSensorSpec d = flt::ho_lab_torque_sensor();
  EXPECT_DOUBLE_EQ(p.front_end_gain, 1.0);
  EXPECT_DOUBLE_EQ(p.adc_max_v, d.adc_ref_v);
  EXPECT_DOUBLE_EQ(p.adc_max_v, 3.3);
  EXPECT_EQ(p.adc_bits, 12);
  EXPECT_DOUBLE_EQ(p.offset_v, 0.7);
  EXPECT_DOUBLE_EQ(p.gain_v_per_nm, 2.6 / 80.0);
  EXPECT_DOUBLE_EQ(p.noise_std_v, 0.003);
}

TEST_F(SensorsTest, NoiseIsDeterministicPerSeed) {
  // GIVEN two noisy sensors with the same seed and one with another WHEN read 100 times THEN the first two agree and the third differs
  AnalogTorqueSensor a(ho_torque_sensor(), 42);
  AnalogTorqueSensor b(ho_torque_sensor(), 42);
  AnalogTorqueSensor c(ho_torque_sensor(), 43);
  bool all_same = true;
  bool any_diff = false;
  for (int i = 0; i < 100; ++i) {
    const double va = a.measure(30.0);
    all_same = all_same && va == b.measure(30.0);
    any_diff = any_diff || va != c.measure(30.0);
  }
  EXPECT_TRUE(all_same);
  EXPECT_TRUE(any_diff);
}

TEST_F(SensorsTest, GmmSensorFollowsEq21AndSaturatesAbove85) {
  // GIVEN Fan's GMM sensor without noise WHEN 50 N·m and 120 N·m are applied THEN 50 N·m reads back and 120 N·m reads 85
  AnalogTorqueSensorParams p = fan_gmm_sensor();
  p.noise_std_v = 0.0;
  AnalogTorqueSensor s(p, 1);
  EXPECT_NEAR(s.measure(50.0), 50.0, s.lsb_nm());
  const double volts = -10.0 + 20.0 * s.last_counts() / 65535.0;
  EXPECT_NEAR(volts, 1.78 + 0.002724 * 50.0, 20.0 / 65535.0);
  EXPECT_NEAR(s.measure(120.0), 85.0, s.lsb_nm());
}

TEST_F(SensorsTest, PasCountsDirectionAndCadence) {
  // GIVEN a 24-pulse quadrature PAS WHEN the crank turns one turn forward at 6 rad/s, then backwards THEN 96 edges, direction +1 then −1, cadence ≈ ±6 rad/s
  PasSensor pas(24, 0.5, 0.01, 0.0);
  double angle = 0.01;
  double t = 0.0;
  const std::int64_t start = pas.edge_count();
  const double dt = 1e-3;
  const int n = static_cast<int>(std::lround(2.0 * kPi / 6.0 / dt));
  for (int i = 0; i < n; ++i) {
    angle += 6.0 * dt;
    t += dt;
    pas.update(angle, t);
  }
  EXPECT_NEAR(static_cast<double>(pas.edge_count() - start), 96.0, 1.0);
  EXPECT_EQ(pas.direction(), 1);
  EXPECT_NEAR(pas.cadence_rad_s(), 6.0, 0.06);
  for (int i = 0; i < 500; ++i) {
    angle -= 3.0 * dt;
    t += dt;
    pas.update(angle, t);
  }
  EXPECT_EQ(pas.direction(), -1);
  EXPECT_NEAR(pas.cadence_rad_s(), -3.0, 0.05);
}

TEST_F(SensorsTest, PasQuadratureChannelsLeadForward) {
  // GIVEN a PAS WHEN stepped edge by edge forward THEN A rises before B (A leads) and the phases cycle 00,10,11,01
  PasSensor pas(12, 0.5, 0.0, 0.0);
  const double edge = 2.0 * kPi / 48.0;
  std::vector<int> states;
  for (int i = 0; i < 4; ++i) {
    states.push_back((pas.channel_a() ? 2 : 0) + (pas.channel_b() ? 1 : 0));
    pas.update((i + 1.5) * edge, 0.01 * (i + 1));
  }
  EXPECT_EQ(states, (std::vector<int>{0, 2, 3, 1}));
}

TEST_F(SensorsTest, PasCadenceTimesOut) {
  // GIVEN a PAS that saw the crank turn WHEN the crank stops for longer than the timeout THEN the cadence is 0
  PasSensor pas(24, 0.5, 0.0, 0.0);
  double t = 0.0;
  double angle = 0.0;
  for (int i = 0; i < 1000; ++i) pas.update(angle += 5e-3, t += 1e-3);
  ASSERT_GT(pas.cadence_rad_s(), 4.0);
  for (int i = 0; i < 100; ++i) pas.update(angle, t += 1e-3);
  EXPECT_LT(pas.cadence_rad_s(), 5.0);  // decaying as 1/(time since the last edge)
  for (int i = 0; i < 500; ++i) pas.update(angle, t += 1e-3);
  EXPECT_EQ(pas.cadence_rad_s(), 0.0);
}

// --- PAS stop detection (sensors.hpp: zero after max(k × period, floor), capped by timeout) ---

constexpr double kRpm = 2.0 * kPi / 60.0;        // rad/s per rpm
constexpr double kPedallingThresholdRadS = 1.0;  // the limiter's default pedalling threshold

// Drives a 24-pulse PAS at 1 kHz along crank_at(t) for duration_s; returns the lowest cadence
// reading after the first 0.2 s (the first edges give no period yet).
template <class CrankAt>
double lowest_cadence_rad_s(PasSensor& pas, CrankAt crank_at, double duration_s) {
  double lowest = 1e9;
  const int ticks = static_cast<int>(std::lround(duration_s / 1e-3));
  for (int i = 1; i <= ticks; ++i) {
    const double t = i * 1e-3;
    pas.update(crank_at(t), t);
    if (t > 0.2) lowest = std::min(lowest, pas.cadence_rad_s());
  }
  return lowest;
}

TEST_F(SensorsTest, PasStopIsDetectedAfterTwoEdgePeriods) {
  // GIVEN a 24-pulse PAS at 40, 60 and 90 rpm WHEN the crank stops dead THEN the cadence is zero within 2 edge periods + 1 tick (not before one period), while the old timeout-only rule stayed above 1 rad/s for 65 ms
  for (const double rpm : {40.0, 60.0, 90.0}) {
    const double omega = rpm * kRpm;
    PasSensor pas(24, 0.5, 0.0, 0.0);
    PasSensor old_rule(24, 0.5, 0.0, 0.0, 1e9, 0.0);  // factor ∞: zero only at the timeout
    double angle = 0.0;
    double t = 0.0;
    for (int i = 0; i < 1000; ++i) {
      angle += omega * 1e-3;
      t += 1e-3;
      pas.update(angle, t);
      old_rule.update(angle, t);
    }
    ASSERT_NEAR(pas.cadence_rad_s(), omega, 0.02 * omega) << rpm;
    const double period_s = pas.edge_angle_rad() / omega;
    const double stop_t = t;
    double zero_after_s = -1.0;
    double old_below_threshold_after_s = -1.0;
    double old_zero_after_s = -1.0;
    for (int i = 0; i < 700; ++i) {
      t += 1e-3;
      pas.update(angle, t);
      old_rule.update(angle, t);
      if (zero_after_s < 0.0 && pas.cadence_rad_s() == 0.0) zero_after_s = t - stop_t;
      if (old_below_threshold_after_s < 0.0 &&
          old_rule.cadence_rad_s() <= kPedallingThresholdRadS) {
        old_below_threshold_after_s = t - stop_t;
      }
      if (old_zero_after_s < 0.0 && old_rule.cadence_rad_s() == 0.0) old_zero_after_s = t - stop_t;
    }
    EXPECT_GE(zero_after_s, period_s) << rpm;
    EXPECT_LE(zero_after_s, 2.0 * period_s + 1e-3 + 1e-9) << rpm;
    // The old rule: 1/t decay below 1 rad/s once one edge angle's worth of time has passed since
    // the last edge (0 to 1 period before the stop), zero at the 0.5 s timeout.
    const double old_threshold_s = pas.edge_angle_rad() / kPedallingThresholdRadS;
    EXPECT_GE(old_below_threshold_after_s, old_threshold_s - period_s) << rpm;
    EXPECT_LE(old_below_threshold_after_s, old_threshold_s + 1e-3 + 1e-9) << rpm;
    EXPECT_GE(old_zero_after_s, 0.5 - period_s) << rpm;
    EXPECT_LE(old_zero_after_s, 0.5 + 1e-3 + 1e-9) << rpm;
    EXPECT_GT(old_below_threshold_after_s, 2.0 * zero_after_s) << rpm;
  }
}

TEST_F(SensorsTest, PasSlowCrankIsCappedByTimeoutAndFloorHoldsAtHighCadence) {
  // GIVEN a PAS WHEN the crank turns at 2 rpm (2 periods = 0.63 s) THEN the 0.5 s timeout caps the stop time; AND WHEN at 200 rpm (2 periods = 6.3 ms) THEN the 10 ms floor sets it: still turning 6 ms after the stop, zero after 14 ms
  PasSensor slow(24, 0.5, 0.0, 0.0);
  double angle = 0.0;
  double t = 0.0;
  for (int i = 0; i < 2000; ++i) slow.update(angle += 2.0 * kRpm * 1e-3, t += 1e-3);
  ASSERT_GT(slow.cadence_rad_s(), 0.0);
  EXPECT_NEAR(slow.stop_after_s(), 0.5, 1e-12);
  PasSensor fast(24, 0.5, 0.0, 0.0);
  const double omega = 200.0 * kRpm;
  for (int i = 0; i < 500; ++i) fast.update(angle += omega * 1e-3, t += 1e-3);
  EXPECT_NEAR(fast.stop_after_s(), PasSensor::kDefaultStopFloorS, 1e-12);
  for (int i = 0; i < 6; ++i) fast.update(angle, t += 1e-3);
  EXPECT_GT(fast.cadence_rad_s(), 0.0);  // < 10 ms since the last edge: decaying, not zero
  for (int i = 0; i < 8; ++i) fast.update(angle, t += 1e-3);
  EXPECT_EQ(fast.cadence_rad_s(), 0.0);
}

TEST_F(SensorsTest, PasNoFalseStopWithWithinStrokeCadenceVariation) {
  // GIVEN a steady rider at 40-90 rpm whose crank speed varies ±30 % within each stroke (twice per turn) WHEN read at 1 kHz for 3 s THEN the cadence never drops to the 1 rad/s pedalling threshold (no false stop) and stays within the stroke's range
  for (double rpm = 40.0; rpm <= 90.0; rpm += 10.0) {
    const double omega0 = rpm * kRpm;
    PasSensor pas(24, 0.5, 0.0, 0.0);
    double angle = 0.0;
    double last_t = 0.0;
    auto crank_at = [&](double t) {
      // θ' = ω0 (1 + 0.3 sin 2θ), integrated in 20 sub-steps per tick.
      const double h = (t - last_t) / 20.0;
      for (int k = 0; k < 20; ++k) angle += omega0 * (1.0 + 0.3 * std::sin(2.0 * angle)) * h;
      last_t = t;
      return angle;
    };
    const double lowest = lowest_cadence_rad_s(pas, crank_at, 3.0);
    EXPECT_GT(lowest, kPedallingThresholdRadS) << rpm;
    EXPECT_GT(lowest, 0.6 * omega0) << rpm;  // the stroke's slowest point is 0.7 ω0
  }
}

// Crank angle for edge intervals alternating long/short around the nominal period, as a
// quadrature sensor with a phase error between its channels produces at a steady cadence.
struct AlternatingEdges {
  double edge_rad;
  double period_s;  // nominal
  double long_ratio;
  double operator()(double t) const {
    const double pair_s = 2.0 * period_s;  // one long + one short interval
    const double pairs = std::floor(t / pair_s);
    const double in_pair = t - pairs * pair_s;
    const double long_s = long_ratio * period_s;
    const double short_s = (2.0 - long_ratio) * period_s;
    const double edges = in_pair < long_s ? in_pair / long_s : 1.0 + (in_pair - long_s) / short_s;
    // The PAS edges sit just inside the segment ends, so the intervals between them are the
    // segment lengths.
    return (2.0 * pairs + edges + 1e-3) * edge_rad;
  }
};

TEST_F(SensorsTest, PasFactorTwoToleratesQuadraturePhaseErrorWhereOnePointFiveFalseStops) {
  // GIVEN edge intervals alternating 1.22 / 0.78 of nominal (20° channel phase error) at 40-90 rpm WHEN read at 1 kHz for 3 s THEN factor 2 never reads zero, factor 1.5 does at 40-70 rpm (so 1.5 is too tight)
  for (double rpm = 40.0; rpm <= 90.0; rpm += 10.0) {
    PasSensor k2(24, 0.5, 0.0, 0.0);
    PasSensor k15(24, 0.5, 0.0, 0.0, 1.5, PasSensor::kDefaultStopFloorS);
    const AlternatingEdges crank{k2.edge_angle_rad(), k2.edge_angle_rad() / (rpm * kRpm), 1.22};
    EXPECT_GT(lowest_cadence_rad_s(k2, crank, 3.0), kPedallingThresholdRadS) << rpm;
    // Above 70 rpm 1.5 × the short interval is under the 10 ms floor, which then saves 1.5.
    if (rpm <= 70.0) {
      EXPECT_EQ(lowest_cadence_rad_s(k15, crank, 3.0), 0.0) << rpm;
    }
  }
}

TEST_F(SensorsTest, HallInterpolationIsBoundedToOneSector) {
  // GIVEN eq (18) WHEN the speed estimate would carry the angle beyond the next edge THEN it stops at θ_{k−1} ± π/3
  EXPECT_NEAR(hall_interpolate_rad(1.0, 100.0, 0.001), 1.1, 1e-12);
  EXPECT_NEAR(hall_interpolate_rad(1.0, 100.0, 1.0), 1.0 + kPi / 3.0, 1e-12);
  EXPECT_NEAR(hall_interpolate_rad(1.0, -100.0, 1.0), 1.0 - kPi / 3.0, 1e-12);
  EXPECT_NEAR(hall_interpolate_rad(1.0, 100.0, -1.0), 1.0, 1e-12);
}

TEST_F(SensorsTest, HallSpeedAndPositionTrackAConstantSpeedWheel) {
  // GIVEN a 20-pole-pair hub at 15 rad/s WHEN sampled at 1 kHz for 1 s THEN the speed is within 1 % and the angle within one sector of the truth, never ahead of the next edge
  HallWheelSensor hall(20, 0.35, 0.5, 0.0, 0.0);
  double worst_gap = 0.0;
  for (int i = 1; i <= 1000; ++i) {
    const double t = i * 1e-3;
    const double wheel = 15.0 * t;
    hall.update(wheel, t);
    if (i > 10) {
      const double truth = std::fmod(20.0 * wheel, 2.0 * kPi);
      double gap = std::abs(hall.electrical_angle_rad() - truth);
      gap = std::min(gap, 2.0 * kPi - gap);
      worst_gap = std::max(worst_gap, gap);
    }
  }
  EXPECT_NEAR(hall.wheel_speed_rad_s(), 15.0, 0.15);
  EXPECT_NEAR(hall.wheel_speed_mps(), 15.0 * 0.35, 0.06);
  EXPECT_LE(worst_gap, kPi / 3.0);
  EXPECT_GE(hall.sector(), 0);
  EXPECT_LT(hall.sector(), 6);
}

TEST_F(SensorsTest, HallSpeedTimesOutWhenTheWheelStops) {
  // GIVEN a Hall sensor that saw motion WHEN the wheel stops for longer than the timeout THEN the speed reads 0
  HallWheelSensor hall(20, 0.35, 0.2, 0.0, 0.0);
  double t = 0.0;
  for (int i = 0; i < 200; ++i) {
    t += 1e-3;
    hall.update(5.0 * t, t);
  }
  ASSERT_GT(hall.wheel_speed_rad_s(), 4.0);
  const double stopped = 5.0 * t;
  for (int i = 0; i < 300; ++i) hall.update(stopped, t += 1e-3);
  EXPECT_EQ(hall.wheel_speed_rad_s(), 0.0);
}

TEST_F(SensorsTest, ButterworthHasUnitDcGainAndRollsOff) {
  // GIVEN a 5 Hz 4th-order Butterworth at 1 kHz WHEN fed a step and a 100 Hz sine THEN it settles to the step and passes < 1e-4 of the sine
  Butterworth4 f(5.0, 1000.0);
  EXPECT_NEAR(f.dc_gain(), 1.0, 1e-12);
  double y = 0.0;
  for (int i = 0; i < 3000; ++i) y = f.step(1.0);
  EXPECT_NEAR(y, 1.0, 1e-9);
  Butterworth4 g(5.0, 1000.0);
  double peak = 0.0;
  for (int i = 0; i < 4000; ++i) {
    const double out = g.step(std::sin(2.0 * kPi * 100.0 * i * 1e-3));
    if (i > 2000) peak = std::max(peak, std::abs(out));
  }
  EXPECT_LT(peak, 1e-4);
  // At the cut-off the gain is 1/√2.
  Butterworth4 h(5.0, 1000.0);
  double pk = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const double out = h.step(std::sin(2.0 * kPi * 5.0 * i * 1e-3));
    if (i > 10000) pk = std::max(pk, std::abs(out));
  }
  EXPECT_NEAR(pk, std::sqrt(0.5), 0.01);
}

TEST_F(SensorsTest, EncoderWithButterworthSmoothsTheQuantisedSpeed) {
  // GIVEN Fan's 243-ppr encoder at 1 kHz WHEN the wheel turns at 15 rad/s THEN the raw speed jumps by whole counts and the filtered one is within 1 %
  EncoderWheelSensor enc(243, 0.35, 5.0, 1e-3, 0.0);
  double raw_max = 0.0;
  for (int i = 1; i <= 3000; ++i) {
    enc.update(15.0 * i * 1e-3);
    raw_max = std::max(raw_max, enc.raw_speed_rad_s());
  }
  EXPECT_NEAR(raw_max, 2.0 * kPi / 243.0 / 1e-3, 1e-9);  // one count per tick
  EXPECT_NEAR(enc.wheel_speed_rad_s(), 15.0, 0.15);
  EXPECT_NEAR(enc.wheel_speed_mps(), 15.0 * 0.35, 0.06);
}

}  // namespace
}  // namespace ebike::sim
