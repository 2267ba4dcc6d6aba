// Unit tests of each piece of the conditioning stage, run on both cores (typed tests): the
// calibration table, zero learning and drift, the electrical window, the filter, PAS trust /
// direction / vibration / stop, wheel speed and its plausibility, the fault book.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "ebike/fixed/conditioning/stage.hpp"
#include "ebike/fixed/host/conditioning_convert.hpp"
#include "ebike/float/conditioning/stage.hpp"
#include "ebike/law/conditioning.hpp"

namespace {

using namespace ebike;
using law::FaultCode;
using law::RawSensorInput;

constexpr double kPi = 3.14159265358979323846;

double d(double x) { return x; }
template <int I, int F>
double d(fixed::Q<I, F> x) {
  return x.to_double();
}

struct FloatCore {
  using Stage = flt::ConditioningStage;
  static flt::ConditioningParams params(const flt::ConditioningParams& p) { return p; }
  static law::ConditionedInput<flt::Numerics> out(const law::ConditionedInput<flt::Numerics>& o) {
    return o;
  }
};
struct FixedCore {
  using Stage = fixed::ConditioningStage;
  static fixed::ConditioningParams params(const flt::ConditioningParams& p) {
    return fixed::host::to_fixed(p);
  }
  static law::ConditionedInput<flt::Numerics> out(const law::ConditionedInput<fixed::Numerics>& o) {
    return fixed::host::to_float(o);
  }
};

// A synthetic raw stream: Ho's sensor on the default 5 V 12-bit ADC (819 counts/V), a 96-edge
// PAS and a 120-sector Hall wheel, at 1 kHz; torque, cadence and speed set per tick.
struct RawStream {
  double t_s = 0.0;
  double crank_rad = 0.0;
  double wheel_rad = 0.0;
  double zero_v = 0.7;
  std::uint32_t noise_state = 12345;
  int noise_counts = 0;  // ± amplitude of a deterministic noise

  static std::uint16_t counts_for(double torque_nm, double zero_v) {
    const double v = zero_v + torque_nm * 2.6 / 80.0;
    return static_cast<std::uint16_t>(std::lround(v * 4095.0 / 5.0));
  }
  // Ho's rectified sine of mean `mean_nm` at the current crank angle (a rider's real torque
  // rises and falls twice per turn; a constant torque while pedalling is a stuck sensor).
  [[nodiscard]] double sine(double mean_nm) const {
    return mean_nm * kPi / 2.0 * std::fabs(std::sin(crank_rad));
  }
  RawSensorInput next(double torque_nm, double cadence_rpm, double speed_mps,
                      std::uint8_t level = 3) {
    t_s += 1e-3;
    crank_rad += cadence_rpm * 2.0 * kPi / 60.0 * 1e-3;
    wheel_rad += speed_mps / 0.35 * 1e-3;
    RawSensorInput r;
    r.dt_us = 1000;
    int n = 0;
    if (noise_counts > 0) {
      noise_state = noise_state * 1664525u + 1013904223u;
      n = static_cast<int>(noise_state >> 24) % (2 * noise_counts + 1) - noise_counts;
    }
    r.torque_adc_counts = static_cast<std::uint16_t>(counts_for(torque_nm, zero_v) + n);
    r.pas_edge_count = static_cast<std::int32_t>(std::floor(crank_rad / (2.0 * kPi / 96.0)));
    const auto sector = static_cast<std::int64_t>(std::floor(wheel_rad * 20.0 / (kPi / 3.0)));
    r.hall_sector = static_cast<std::uint8_t>(((sector % 6) + 6) % 6);
    r.encoder_count = static_cast<std::int32_t>(std::floor(wheel_rad * 243.0 / (2.0 * kPi)));
    r.assist_level = level;
    return r;
  }
};

template <class Core>
class ConditioningPiecesTest : public ::testing::Test {
 protected:
  using Stage = typename Core::Stage;
  flt::ConditioningParams p_{};
  law::ConditionedInput<flt::Numerics> run(Stage& s, const RawSensorInput& r) {
    return Core::out(s.step(r));
  }
  // Power-on with no foot, then pedalling at 60 rpm, 20 N·m, 4 m/s for `ms`.
  law::ConditionedInput<flt::Numerics> warm(Stage& s, RawStream& raw, int ms) {
    law::ConditionedInput<flt::Numerics> o;
    for (int i = 0; i < 300; ++i) o = run(s, raw.next(0.0, 0.0, 0.0));
    for (int i = 0; i < ms; ++i) o = run(s, raw.next(raw.sine(20.0), 60.0, 4.0));
    return o;
  }
};

using Cores = ::testing::Types<FloatCore, FixedCore>;
class CoreNames {
 public:
  template <class T>
  static std::string GetName(int) {
    return std::is_same_v<T, FloatCore> ? "float" : "fixed";
  }
};
TYPED_TEST_SUITE(ConditioningPiecesTest, Cores, CoreNames);

bool has(std::uint32_t faults, FaultCode c) { return (faults & law::fault_bit(c)) != 0u; }

TYPED_TEST(ConditioningPiecesTest, CalibrationTableInterpolatesAndSaturates) {
  // GIVEN a three-point non-linear table WHEN counts fall inside, below and above it THEN
  // the torque is the piecewise-linear value, zero below the zero and the top value saturated.
  this->p_.calibration = {{{0, 0.0}, {1000, 30.0}, {2000, 80.0}}};
  this->p_.calibration_points = 3;
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  bool sat = false;
  EXPECT_NEAR(d(stage.torque().calibrate(500 * 256, sat)), 15.0, 1e-6);
  EXPECT_FALSE(sat);
  EXPECT_NEAR(d(stage.torque().calibrate(1500 * 256, sat)), 55.0, 1e-6);
  EXPECT_NEAR(d(stage.torque().calibrate(-300, sat)), 0.0, 1e-9);
  EXPECT_NEAR(d(stage.torque().calibrate(2500 * 256, sat)), 80.0, 1e-6);
  EXPECT_TRUE(sat);
}

TYPED_TEST(ConditioningPiecesTest, ZeroIsTheMinimumOverTheStartupWindow) {
  // GIVEN a sensor whose zero is 0.72 V, ±3 counts noise, and a foot landing on the pedal
  // 120 ms after power-on WHEN the 200 ms window ends THEN the zero is the noise floor's
  // minimum (within 3 counts of 0.72 V), not the foot's torque, and no fault remains.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  raw.zero_v = 0.72;
  raw.noise_counts = 3;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 120; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  EXPECT_TRUE(has(o.faults, FaultCode::kTorqueCalibrating));
  EXPECT_EQ(o.assist_scale, 0.0);
  for (int i = 0; i < 200; ++i) o = this->run(stage, raw.next(30.0, 0, 0));
  EXPECT_FALSE(has(o.faults, FaultCode::kTorqueCalibrating));
  EXPECT_NEAR(o.zero_x256 / 256.0, 0.72 * 819.0, 4.0);
  EXPECT_NEAR(o.input.pedal_torque_nm, 30.0,
              1.0);  // the foot's torque is measured, not learnt away
  EXPECT_EQ(o.faults & law::kZeroAssistMask, 0u);
}

TYPED_TEST(ConditioningPiecesTest, FootOnPedalAtPowerOnDefersAndLearnsWhilePedalling) {
  // GIVEN 25 N·m on the pedal for the whole start-up window (TSDZ2 OSF issue 123) WHEN the
  // window ends THEN no zero-assist fault (only kTorqueOffsetDeferred, the nominal zero in
  // use) AND once pedalling passes a dead centre the zero is learnt and the deferral clears.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  raw.zero_v = 0.74;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 400; ++i) o = this->run(stage, raw.next(25.0, 0, 0));
  EXPECT_TRUE(has(o.faults, FaultCode::kTorqueOffsetDeferred));
  EXPECT_EQ(o.faults & law::kZeroAssistMask, 0u);
  EXPECT_NEAR(o.input.pedal_torque_nm, 25.0 + 0.04 * 80.0 / 2.6, 0.3);  // nominal zero: +1.2 N·m
  // Pedalling: Ho's rectified sine touches zero at each dead centre.
  for (int i = 0; i < 2000; ++i) {
    const double torque = 30.0 * std::fabs(std::sin(raw.crank_rad));
    o = this->run(stage, raw.next(torque, 60.0, 3.0));
  }
  EXPECT_FALSE(has(o.faults, FaultCode::kTorqueOffsetDeferred));
  EXPECT_NEAR(o.zero_x256 / 256.0, 0.74 * 819.0, 6.0);  // min of 1 ms samples near a dead centre
}

TYPED_TEST(ConditioningPiecesTest, ImplausibleZeroLatchesUntilRiderReset) {
  // GIVEN a reading of 0.55 V at power-on (below the 0.6–0.8 V window, above open) WHEN the
  // window ends THEN kTorqueOffsetImplausible latches with zero assist AND a rider reset with
  // a healthy reading relearns and clears it.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  raw.zero_v = 0.55;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  EXPECT_TRUE(has(o.faults, FaultCode::kTorqueOffsetImplausible));
  EXPECT_EQ(o.assist_scale, 0.0);
  raw.zero_v = 0.7;
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  EXPECT_TRUE(has(o.faults, FaultCode::kTorqueOffsetImplausible));
  stage.rider_reset();
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  EXPECT_FALSE(has(o.faults, FaultCode::kTorqueOffsetImplausible));
  EXPECT_EQ(o.assist_scale, 1.0);
}

TYPED_TEST(ConditioningPiecesTest, ZeroFollowsSlowDriftWhileIdle) {
  // GIVEN a learnt zero and a sensor drifting +0.02 V (16 counts) over 20 s while nobody
  // pushes WHEN 30 s pass THEN the zero has followed to within 2 counts and the idle torque
  // reads < 0.1 N·m (without tracking it would read 0.6 N·m).
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 30000; ++i) {
    raw.zero_v = 0.7 + 0.02 * std::min(1.0, i / 20000.0);
    o = this->run(stage, raw.next(0.0, 0, 0));
  }
  EXPECT_NEAR(o.zero_x256 / 256.0, 0.72 * 819.0, 2.0);
  EXPECT_LT(o.input.pedal_torque_nm, 0.1);
}

TYPED_TEST(ConditioningPiecesTest, OpenCircuitZeroesWithinThreeTicksWithoutSpike) {
  // GIVEN pedalling at 20 N·m mean WHEN the signal wire opens (reads 0.1 V) THEN kTorqueOpen
  // within 3 ms, the conditioned torque never exceeds the stroke's peak and is 0 with scale 0 from then on;
  // WHEN the wire is restored THEN assist returns after the 500 ms clear time.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  this->warm(stage, raw, 500);
  int detected_ms = -1;
  for (int i = 0; i < 100; ++i) {
    RawSensorInput r = raw.next(raw.sine(20.0), 60.0, 4.0);
    r.torque_adc_counts = 82;
    const auto o = this->run(stage, r);
    EXPECT_LE(o.input.pedal_torque_nm, 20.0 * kPi / 2.0 + 0.5);  // the stroke's peak
    if (detected_ms < 0 && has(o.faults, FaultCode::kTorqueOpen)) detected_ms = i + 1;
    if (detected_ms > 0) {
      EXPECT_EQ(o.assist_scale, 0.0);
    }
  }
  EXPECT_EQ(detected_ms, 3);
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 499; ++i) o = this->run(stage, raw.next(raw.sine(20.0), 60.0, 4.0));
  EXPECT_TRUE(has(o.faults, FaultCode::kTorqueOpen));
  for (int i = 0; i < 10; ++i) o = this->run(stage, raw.next(raw.sine(20.0), 60.0, 4.0));
  EXPECT_FALSE(has(o.faults, FaultCode::kTorqueOpen));
  EXPECT_EQ(o.assist_scale, 1.0);
  EXPECT_EQ(stage.faults().count(FaultCode::kTorqueOpen), 1u);
}

TYPED_TEST(ConditioningPiecesTest, ThirdElectricalFaultLatches) {
  // GIVEN an intermittent short (3.8 V for 10 ms, then 600 ms healthy) WHEN it occurs a third
  // time THEN kTorqueShort stays latched (assist zero) until rider_reset().
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  this->warm(stage, raw, 200);
  law::ConditionedInput<flt::Numerics> o;
  for (int k = 0; k < 3; ++k) {
    for (int i = 0; i < 10; ++i) {
      RawSensorInput r = raw.next(raw.sine(20.0), 60.0, 4.0);
      r.torque_adc_counts = 3112;
      o = this->run(stage, r);
    }
    for (int i = 0; i < 600; ++i) o = this->run(stage, raw.next(raw.sine(20.0), 60.0, 4.0));
  }
  EXPECT_TRUE(has(o.faults, FaultCode::kTorqueShort));
  EXPECT_EQ(o.assist_scale, 0.0);
  EXPECT_EQ(stage.faults().count(FaultCode::kTorqueShort), 3u);
  stage.rider_reset();
  for (int i = 0; i < 600; ++i) o = this->run(stage, raw.next(raw.sine(20.0), 60.0, 4.0));
  EXPECT_FALSE(has(o.faults, FaultCode::kTorqueShort));
}

TYPED_TEST(ConditioningPiecesTest, MedianRejectsOneSampleSpike) {
  // GIVEN steady 10 N·m WHEN one sample reads 70 N·m (EMI) THEN the conditioned torque moves
  // by less than 0.1 N·m.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(10.0, 60.0, 4.0));
  const double before = o.input.pedal_torque_nm;
  double worst = 0.0;
  for (int i = 0; i < 20; ++i) {
    RawSensorInput r = raw.next(10.0, 60.0, 4.0);
    if (i == 5) r.torque_adc_counts = RawStream::counts_for(70.0, 0.7);
    o = this->run(stage, r);
    worst = std::max(worst, std::fabs(o.input.pedal_torque_nm - before));
  }
  EXPECT_LT(worst, 0.1);
}

TYPED_TEST(ConditioningPiecesTest, CadenceTrustedFromSecondForwardEdge) {
  // GIVEN a crank starting from rest at 60 rpm WHEN the first edge arrives THEN not trusted;
  // WHEN the second arrives THEN trusted with a cadence > 0; after 1 s the cadence is within
  // 3 % of 2π rad/s.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  raw.crank_rad = 0.001;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  int edges_seen = 0;
  std::int64_t first_trusted_edges = -1;
  for (int i = 0; i < 1000; ++i) {
    o = this->run(stage, raw.next(15.0, 60.0, 0.0));
    edges_seen = static_cast<int>(o.crank_edges);
    if (first_trusted_edges < 0 && o.cadence_trusted) {
      first_trusted_edges = edges_seen;
      EXPECT_GT(o.input.cadence_rad_s, 0.0);
    }
  }
  EXPECT_EQ(first_trusted_edges, 2);
  EXPECT_NEAR(o.input.cadence_rad_s, 2.0 * kPi, 0.03 * 2.0 * kPi);
}

TYPED_TEST(ConditioningPiecesTest, BackpedallingGivesZeroCadence) {
  // GIVEN pedalling forward WHEN the rider pedals backward at 40 rpm THEN cadence is 0, not
  // trusted, and kBackpedal is reported.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  this->warm(stage, raw, 1000);
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 500; ++i) o = this->run(stage, raw.next(5.0, -40.0, 4.0));
  EXPECT_EQ(o.input.cadence_rad_s, 0.0);
  EXPECT_FALSE(o.cadence_trusted);
  EXPECT_TRUE(has(o.faults, FaultCode::kBackpedal));
}

TYPED_TEST(ConditioningPiecesTest, VibrationNeverMakesCadence) {
  // GIVEN a crank rocking one edge back and forth every 3 ms (vibration) WHEN 2 s pass THEN
  // the cadence is never trusted, never non-zero, and kCadenceVibration is reported.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  bool ever = false;
  for (int i = 0; i < 2000; ++i) {
    RawSensorInput r = raw.next(12.0, 0.0, 0.0);
    r.pas_edge_count = (i / 3) % 2;
    o = this->run(stage, r);
    ever = ever || o.cadence_trusted || o.input.cadence_rad_s != 0.0;
  }
  EXPECT_FALSE(ever);
  EXPECT_TRUE(has(o.faults, FaultCode::kCadenceVibration));
}

TYPED_TEST(ConditioningPiecesTest, StopTimeoutShortensWithSpeed) {
  // GIVEN the PAS stop distance 0.30 m WHEN the wheel speed is 1, 3 and 7 m/s THEN the stop
  // cap is 300, 100 and 42.9 ms (time to roll 0.30 m), and 500 ms at standstill.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  using Speed = decltype(stage.wheel().speed_mps());
  auto cap = [&](double v) {
    if constexpr (std::is_same_v<Speed, double>) {
      return stage.cadence().speed_cap_us(v);
    } else {
      return stage.cadence().speed_cap_us(fixed::from_double<fixed::Q8_23>(v));
    }
  };
  EXPECT_NEAR(cap(1.0), 300000.0, 20.0);
  EXPECT_NEAR(cap(3.0), 100000.0, 20.0);
  EXPECT_NEAR(cap(7.0), 42857.0, 20.0);
  EXPECT_EQ(cap(0.0), 500000u);
}

TYPED_TEST(ConditioningPiecesTest, CadenceStopsWithinTwoPeriods) {
  // GIVEN 60 rpm (an edge every 10.4 ms) WHEN the crank stops THEN cadence reads 0 within
  // 25 ms (2 periods + one tick of quantisation).
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  this->warm(stage, raw, 1000);
  int stopped_ms = -1;
  for (int i = 0; i < 200 && stopped_ms < 0; ++i) {
    if (this->run(stage, raw.next(0.0, 0.0, 4.0)).input.cadence_rad_s == 0.0) stopped_ms = i + 1;
  }
  EXPECT_GT(stopped_ms, 0);
  EXPECT_LE(stopped_ms, 25);
}

TYPED_TEST(ConditioningPiecesTest, HallWheelSpeedIsAccurate) {
  // GIVEN a steady 5 m/s on the Hall sectors WHEN 1 s passes THEN the speed is within 2 %.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 1000; ++i) o = this->run(stage, raw.next(0.0, 0.0, 5.0));
  EXPECT_NEAR(o.input.wheel_speed_mps, 5.0, 0.1);
  EXPECT_EQ(o.faults & law::fault_bit(FaultCode::kWheelImplausible), 0u);
}

TYPED_TEST(ConditioningPiecesTest, EncoderWheelSpeedIsAccurate) {
  // GIVEN an encoder of 243 pulses per turn at 4 m/s WHEN 1 s passes THEN within 3 %.
  this->p_.wheel_source = law::WheelSource::kEncoder;
  this->p_.wheel_edges_per_rev = 243;
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 1000; ++i) o = this->run(stage, raw.next(0.0, 0.0, 4.0));
  EXPECT_NEAR(o.input.wheel_speed_mps, 4.0, 0.12);
}

TYPED_TEST(ConditioningPiecesTest, SkippedSectorAndJumpAreRejected) {
  // GIVEN 5 m/s WHEN one Hall sample reads a sector three away (glitch) THEN the speed stays
  // within 0.5 m/s of 5 (the lost edge is 1/12 of the span) and kWheelImplausible is reported.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 1000; ++i) o = this->run(stage, raw.next(0.0, 0.0, 5.0));
  bool flagged = false;
  double worst = 0.0;
  for (int i = 0; i < 50; ++i) {
    RawSensorInput r = raw.next(0.0, 0.0, 5.0);
    if (i == 10) r.hall_sector = static_cast<std::uint8_t>((r.hall_sector + 3) % 6);
    o = this->run(stage, r);
    flagged = flagged || has(o.faults, FaultCode::kWheelImplausible);
    worst = std::max(worst, std::fabs(o.input.wheel_speed_mps - 5.0));
  }
  EXPECT_TRUE(flagged);
  EXPECT_LT(worst, 0.5);
}

TYPED_TEST(ConditioningPiecesTest, SpeedLossWhilePedallingGivesLimp) {
  // GIVEN pedalling at 20 N·m, 60 rpm, 4 m/s WHEN the Hall signal freezes (TSDZ2 OSF E08)
  // THEN kWheelSpeedLost with scale 0.5 after 2 s (+ the 500 ms stop timeout), never before
  // 2 s; WHEN the signal returns THEN full assist after 1 s.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  this->warm(stage, raw, 1000);
  int detected_ms = -1;
  law::ConditionedInput<flt::Numerics> o;
  const std::uint8_t frozen = raw.next(raw.sine(20.0), 60.0, 4.0).hall_sector;
  for (int i = 0; i < 3000; ++i) {
    RawSensorInput r = raw.next(raw.sine(20.0), 60.0, 4.0);
    r.hall_sector = frozen;
    o = this->run(stage, r);
    if (detected_ms < 0 && has(o.faults, FaultCode::kWheelSpeedLost)) detected_ms = i + 1;
  }
  EXPECT_GE(detected_ms, 2000);
  EXPECT_LE(detected_ms, 2600);
  EXPECT_DOUBLE_EQ(o.assist_scale, 0.5);
  for (int i = 0; i < 1200; ++i) o = this->run(stage, raw.next(raw.sine(20.0), 60.0, 4.0));
  EXPECT_FALSE(has(o.faults, FaultCode::kWheelSpeedLost));
  EXPECT_EQ(o.assist_scale, 1.0);
}

TYPED_TEST(ConditioningPiecesTest, InvalidHallCodeGivesLimp) {
  // GIVEN riding WHEN the Hall code reads 000/111 for 20 ms THEN kHallInvalid, limp scale.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  this->warm(stage, raw, 500);
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 20; ++i) {
    RawSensorInput r = raw.next(raw.sine(20.0), 60.0, 4.0);
    r.hall_sector = law::kNoHallSector;
    o = this->run(stage, r);
  }
  EXPECT_TRUE(has(o.faults, FaultCode::kHallInvalid));
  EXPECT_DOUBLE_EQ(o.assist_scale, 0.5);
}

TYPED_TEST(ConditioningPiecesTest, TorqueWithoutCadenceZeroesAfterThreeSeconds) {
  // GIVEN 30 N·m with the crank still (stuck-high sensor, or a lost PAS; VESC PR 726) WHEN 3 s
  // pass THEN kTorqueWithoutCadence with scale 0 (not before 3 s); WHEN the crank turns
  // THEN it clears on the trusted cadence.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  int detected_ms = -1;
  for (int i = 0; i < 3500; ++i) {
    o = this->run(stage, raw.next(30.0, 0.0, 0.0));
    if (detected_ms < 0 && has(o.faults, FaultCode::kTorqueWithoutCadence)) detected_ms = i + 1;
  }
  EXPECT_GE(detected_ms, 3000);
  EXPECT_LE(detected_ms, 3010);
  EXPECT_EQ(o.assist_scale, 0.0);
  EXPECT_EQ(o.input.pedal_torque_nm, 0.0);
  for (int i = 0; i < 100; ++i) o = this->run(stage, raw.next(30.0, 60.0, 1.0));
  EXPECT_FALSE(has(o.faults, FaultCode::kTorqueWithoutCadence));
}

TYPED_TEST(ConditioningPiecesTest, FlatTorqueWhilePedallingLatchesStuck) {
  // GIVEN pedalling at 60 rpm WHEN the torque reads a constant 25 N·m (frozen sensor) THEN
  // kTorqueStuck latches after 3 whole turns (≤ 4 s) AND a varying torque does not trip it.
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  law::ConditionedInput<flt::Numerics> o;
  for (int i = 0; i < 300; ++i) o = this->run(stage, raw.next(0.0, 0, 0));
  for (int i = 0; i < 5000; ++i) {
    o = this->run(stage, raw.next(30.0 * std::fabs(std::sin(raw.crank_rad)), 60.0, 4.0));
  }
  EXPECT_FALSE(has(o.faults, FaultCode::kTorqueStuck));
  int detected_ms = -1;
  for (int i = 0; i < 5000; ++i) {
    o = this->run(stage, raw.next(25.0, 60.0, 4.0));
    if (detected_ms < 0 && has(o.faults, FaultCode::kTorqueStuck)) detected_ms = i + 1;
  }
  EXPECT_GT(detected_ms, 2000);
  EXPECT_LE(detected_ms, 4100);
  EXPECT_EQ(o.assist_scale, 0.0);
}

TYPED_TEST(ConditioningPiecesTest, BadConfigNeverAssists) {
  // GIVEN a calibration table that is not increasing WHEN stepped THEN kBadConfig, scale 0,
  // also after a rider reset.
  this->p_.calibration = {{{0, 0.0}, {1000, 40.0}, {900, 80.0}}};
  typename TypeParam::Stage stage(TypeParam::params(this->p_));
  RawStream raw;
  auto o = this->run(stage, raw.next(10.0, 60.0, 3.0));
  EXPECT_TRUE(has(o.faults, FaultCode::kBadConfig));
  stage.rider_reset();
  o = this->run(stage, raw.next(10.0, 60.0, 3.0));
  EXPECT_TRUE(has(o.faults, FaultCode::kBadConfig));
  EXPECT_EQ(o.assist_scale, 0.0);
}

class FaultBookTest : public ::testing::Test {};

TEST_F(FaultBookTest, CountsOccurrencesAndLatchesBySeverity) {
  // GIVEN an empty book WHEN a latched-severity fault is raised and cleared THEN it stays
  // active until rider_reset, counts 1, and zero_assist holds; a reduced fault gives limp.
  law::FaultBook b;
  b.set(FaultCode::kTorqueStuck, true);
  b.set(FaultCode::kTorqueStuck, false);
  EXPECT_TRUE(b.active(FaultCode::kTorqueStuck));
  EXPECT_TRUE(b.zero_assist());
  b.rider_reset();
  EXPECT_FALSE(b.active(FaultCode::kTorqueStuck));
  EXPECT_EQ(b.count(FaultCode::kTorqueStuck), 1u);
  b.set(FaultCode::kWheelSpeedLost, true);
  EXPECT_TRUE(b.reduced_assist());
  EXPECT_FALSE(b.zero_assist());
}

TEST_F(FaultBookTest, TableIsIndexedByCode) {
  // GIVEN the fault table WHEN indexed THEN every entry's code is its index (bit = 1 << code).
  for (std::size_t i = 0; i < law::kFaultCount; ++i) {
    EXPECT_EQ(static_cast<std::size_t>(law::kFaultTable[i].code), i);
  }
}

}  // namespace
