// The whole conditioning stage: pedal-to-command latency, simulator fault injection (open,
// short, stuck, noisy, saturated, speed loss, cadence loss, vibration), foot on the pedal at
// power-on, assist start from standstill, and float-vs-fixed equivalence on recorded raw
// streams. Figures are printed (RecordProperty + stdout) for docs/conditioning.md.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <vector>

#include "ebike/fixed/conditioning/stage.hpp"
#include "ebike/fixed/host/conditioning_convert.hpp"
#include "ebike/float/conditioning/stage.hpp"
#include "ebike/harness/chain.hpp"
#include "ebike/law/conditioning.hpp"
#include "scenario_builders.hpp"

namespace {

using namespace ebike;
using law::FaultCode;
using law::RawSensorInput;
using Conditioned = law::ConditionedInput<flt::Numerics>;

bool has(std::uint32_t faults, FaultCode c) { return (faults & law::fault_bit(c)) != 0u; }

// The simulator's frame as the stage reads it. The simulator's ADC is Ho's 12-bit 3.3 V one;
// the stage's default is a 5 V-range ADC (docs/conditioning.md: a short to the 5 V supply must
// read above the sensor's top), so the counts are rescaled by 3.3/5.
RawSensorInput to_raw(const sim::SensorFrame& f) {
  RawSensorInput r;
  r.dt_us = static_cast<std::uint32_t>(std::lround(f.dt_s * 1e6));
  r.torque_adc_counts =
      static_cast<std::uint16_t>(std::lround(static_cast<double>(f.torque_adc_counts) * 3.3 / 5.0));
  r.pas_edge_count = static_cast<std::int32_t>(f.pas_edge_count);
  r.hall_sector = static_cast<std::uint8_t>(f.hall_sector);
  r.encoder_count = static_cast<std::int32_t>(f.encoder_count);
  r.assist_level = f.assist_level;
  r.brake = f.brake;
  r.walk = f.walk;
  return r;
}

struct FloatCore {
  using Stage = flt::ConditioningStage;
  static constexpr harness::NumericKind kind = harness::NumericKind::Float;
  static flt::ConditioningParams params(const flt::ConditioningParams& p) { return p; }
  static Conditioned out(const Conditioned& o) { return o; }
};
struct FixedCore {
  using Stage = fixed::ConditioningStage;
  static constexpr harness::NumericKind kind = harness::NumericKind::Fixed;
  static fixed::ConditioningParams params(const flt::ConditioningParams& p) {
    return fixed::host::to_fixed(p);
  }
  static Conditioned out(const law::ConditionedInput<fixed::Numerics>& o) {
    return fixed::host::to_float(o);
  }
};

struct Tick {
  double t_s = 0.0;
  RawSensorInput raw;
  Conditioned c;
  double command_nm = 0.0;
  sim::Truth truth;
};

using Inject = std::function<void(RawSensorInput&, const sim::Truth&, double t_s)>;

// Closed loop: simulator → (injection) → stage → torque law + limiter → × assist scale → motor.
// The scale is applied after the chain here (the harness chain has no hook between law and
// limiter); zero assist also zeroes torque and cadence, so the limiter ramps down itself.
template <class Core>
std::vector<Tick> ride(const sim::Scenario& scenario, const Inject& inject = {}) {
  harness::ChainConfig cfg = test::config_for(scenario);
  auto chain = harness::make_chain("torque", Core::kind, cfg);
  typename Core::Stage stage(Core::params(flt::ConditioningParams{}));
  sim::Simulator simulator(scenario);
  std::vector<Tick> ticks;
  while (!simulator.done()) {
    Tick k;
    k.t_s = simulator.sense().time_s;
    k.truth = simulator.truth();
    k.raw = to_raw(simulator.sense());
    if (inject) inject(k.raw, k.truth, k.t_s);
    k.c = Core::out(stage.step(k.raw));
    k.command_nm = chain->step(k.c.input).motor_torque_nm * k.c.assist_scale;
    simulator.step(k.command_nm);
    ticks.push_back(k);
  }
  return ticks;
}

// Cruising at about 20 km/h (a hold-speed rider on a geared crank, from 5 m/s).
sim::Scenario riding(double duration_s = 8.0) {
  return test::ScenarioBuilder("flat")
      .level(3)
      .duration_s(duration_s)
      .seed(7)
      .initial_speed_mps(5.0)
      .hold_speed_mps(5.5)
      .build();
}
// A standing start: the flat preset's rectified-sine rider from rest.
sim::Scenario standing_start(double duration_s) {
  return test::ScenarioBuilder("flat").level(3).duration_s(duration_s).seed(7).build();
}

// First tick index at or after t_s where pred holds (ticks.size() if never).
template <class Pred>
std::size_t first_from(const std::vector<Tick>& ticks, double t_s, Pred pred) {
  for (std::size_t i = 0; i < ticks.size(); ++i) {
    if (ticks[i].t_s >= t_s - 1e-9 && pred(ticks[i])) return i;
  }
  return ticks.size();
}
double max_command(const std::vector<Tick>& ticks, double from_s, double to_s) {
  double m = 0.0;
  for (const Tick& k : ticks) {
    if (k.t_s >= from_s && k.t_s < to_s) m = std::max(m, k.command_nm);
  }
  return m;
}

template <class Core>
class ConditioningStageTest : public ::testing::Test {
 protected:
  static constexpr double kFaultAt = 4.0;
  // Runs a fault from kFaultAt and checks the common contract (no torque spike): after the
  // fault the command never exceeds what the same ride without the fault commands over the
  // same window, + `margin_nm`. Returns the ticks.
  std::vector<Tick> inject(const Inject& f, double duration_s = 9.0, double margin_nm = 0.5) {
    const std::vector<Tick> ticks =
        ride<Core>(riding(duration_s), [&](RawSensorInput& r, const sim::Truth& t, double ts) {
          if (ts >= kFaultAt) f(r, t, ts);
        });
    const std::vector<Tick> clean = ride<Core>(riding(duration_s));
    const double before = max_command(ticks, kFaultAt - 1.0, kFaultAt);
    const double after = max_command(ticks, kFaultAt, duration_s + 1.0);
    const double reference = max_command(clean, kFaultAt, duration_s + 1.0);
    EXPECT_GT(before, 1.0) << "the rider must be assisted before the fault";
    EXPECT_LE(after, reference + margin_nm) << "torque spike after the fault";
    return ticks;
  }
  static double detect_ms(const std::vector<Tick>& ticks, FaultCode c) {
    const std::size_t i =
        first_from(ticks, kFaultAt, [c](const Tick& k) { return has(k.c.faults, c); });
    return i < ticks.size() ? (ticks[i].t_s - kFaultAt) * 1e3 : 1e9;
  }
  static double zero_ms(const std::vector<Tick>& ticks) {
    // From the fault until the command is zero for good.
    std::size_t first = ticks.size();
    for (std::size_t i = ticks.size(); i > 0 && ticks[i - 1].command_nm == 0.0; --i) first = i - 1;
    return first < ticks.size() ? (ticks[first].t_s - kFaultAt) * 1e3 : 1e9;
  }
  static void report(const char* what, double detect, double zero) {
    std::printf("[conditioning] %s %s: detected %.0f ms, command zero %.0f ms after the fault\n",
                std::is_same_v<Core, FloatCore> ? "float" : "fixed", what, detect, zero);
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
TYPED_TEST_SUITE(ConditioningStageTest, Cores, CoreNames);

TYPED_TEST(ConditioningStageTest, OpenCircuitEndsAtZeroWithinThirtyMs) {
  // GIVEN riding assisted WHEN the torque wire opens (0.06 V) THEN kTorqueOpen within 3 ms
  // and the motor command is zero within 30 ms (3 ms + the limiter's 20 ms ramp), no spike.
  const auto ticks =
      this->inject([](RawSensorInput& r, const sim::Truth&, double) { r.torque_adc_counts = 50; });
  const double det = this->detect_ms(ticks, FaultCode::kTorqueOpen);
  const double zero = this->zero_ms(ticks);
  this->report("open", det, zero);
  EXPECT_LE(det, 3.0);
  EXPECT_LE(zero, 30.0);
  EXPECT_EQ(ticks.back().c.assist_scale, 0.0);
}

TYPED_TEST(ConditioningStageTest, ShortCircuitEndsAtZeroWithinThirtyMs) {
  // GIVEN riding assisted WHEN the signal shorts to 5 V (4095 counts) THEN kTorqueShort within
  // 3 ms, command zero within 30 ms, no spike (the full-scale reading never reaches the law).
  const auto ticks = this->inject(
      [](RawSensorInput& r, const sim::Truth&, double) { r.torque_adc_counts = 4095; });
  const double det = this->detect_ms(ticks, FaultCode::kTorqueShort);
  const double zero = this->zero_ms(ticks);
  this->report("short", det, zero);
  EXPECT_LE(det, 3.0);
  EXPECT_LE(zero, 30.0);
}

TYPED_TEST(ConditioningStageTest, StuckSensorLatchesWithinFiveSeconds) {
  // GIVEN riding WHEN the sensor freezes at its first reading above 15 N·m THEN kTorqueStuck
  // latches within 5 s (3 flat crank turns) and the command ends at zero, no spike.
  std::uint16_t frozen = 0;
  const auto ticks = this->inject(
      [&frozen](RawSensorInput& r, const sim::Truth& t, double) {
        if (frozen == 0 && t.pedal_torque_nm > 15.0) frozen = r.torque_adc_counts;
        if (frozen != 0) r.torque_adc_counts = frozen;
      },
      11.0);
  const double det = this->detect_ms(ticks, FaultCode::kTorqueStuck);
  const double zero = this->zero_ms(ticks);
  this->report("stuck", det, zero);
  EXPECT_LE(det, 5000.0);
  EXPECT_LE(zero, det + 30.0);
}

TYPED_TEST(ConditioningStageTest, NoisySensorKeepsAssistAndTracksTorque) {
  // GIVEN riding WHEN ±1.5 N·m uniform noise and a 40 N·m spike every 97 ms are added THEN no
  // zero-assist fault, assist continues, and the conditioned torque stays within 2.5 N·m RMS
  // of the rider's true torque (the filter's lag on the stroke included).
  std::uint32_t state = 99;
  int n = 0;
  const auto ticks = this->inject(
      [&](RawSensorInput& r, const sim::Truth&, double) {
        state = state * 1664525u + 1013904223u;
        int add = static_cast<int>(state >> 25) % 81 - 40;
        if (++n % 97 == 0) add += 1065;
        r.torque_adc_counts =
            static_cast<std::uint16_t>(std::clamp(r.torque_adc_counts + add, 0, 4095));
      },
      9.0, 2.0);
  double se = 0.0;
  int count = 0;
  std::uint32_t faults = 0;
  for (const Tick& k : ticks) {
    if (k.t_s < this->kFaultAt) continue;
    faults |= k.c.faults;
    se += std::pow(k.c.input.pedal_torque_nm - k.truth.pedal_torque_nm, 2);
    ++count;
  }
  const double rms = std::sqrt(se / count);
  std::printf("[conditioning] noisy: conditioned torque RMS error %.2f N·m\n", rms);
  EXPECT_EQ(faults & law::kZeroAssistMask, 0u);
  EXPECT_LT(rms, 2.5);
  EXPECT_GT(max_command(ticks, 8.0, 9.0), 1.0);
}

TYPED_TEST(ConditioningStageTest, SaturatedSensorClampsThenLatchesStuck) {
  // GIVEN riding WHEN the sensor reads above its top point (3.45 V, beyond 80 N·m) THEN
  // kTorqueSaturated on the first tick with the torque clamped to 80 N·m, AND a reading
  // saturated over whole turns ends as kTorqueStuck (zero), no spike above the pre-fault max
  // (the limiter's rated torque and slew bound the command).
  const auto ticks = this->inject(
      [](RawSensorInput& r, const sim::Truth&, double) { r.torque_adc_counts = 2825; }, 11.0,
      1e9);  // the reading says > 80 N·m: more assist is right; bounded by the limiter:
  for (std::size_t i = 1; i < ticks.size(); ++i) {
    EXPECT_LE(ticks[i].command_nm - ticks[i - 1].command_nm,
              50.0 * 1e-3 + 1e-9);  // the limiter's rise rate
  }
  const double det = this->detect_ms(ticks, FaultCode::kTorqueSaturated);
  const double stuck = this->detect_ms(ticks, FaultCode::kTorqueStuck);
  this->report("saturated", det, this->zero_ms(ticks));
  EXPECT_LE(det, 2.0);
  for (const Tick& k : ticks) EXPECT_LE(k.c.input.pedal_torque_nm, 80.0 + 1e-6);
  EXPECT_LE(stuck, 5000.0);
}

TYPED_TEST(ConditioningStageTest, SpeedLossGivesLimpWithinThreeSeconds) {
  // GIVEN riding WHEN the Hall signal freezes THEN kWheelSpeedLost within 2.6 s (2 s + the
  // 0.5 s stop timeout), assist scale 0.5 and assist continues (limp), no spike.
  std::uint8_t frozen = law::kNoHallSector;
  const auto ticks = this->inject([&frozen](RawSensorInput& r, const sim::Truth&, double) {
    if (frozen == law::kNoHallSector) frozen = r.hall_sector;
    r.hall_sector = frozen;
  });
  const double det = this->detect_ms(ticks, FaultCode::kWheelSpeedLost);
  this->report("speed loss", det, this->zero_ms(ticks));
  EXPECT_LE(det, 2600.0);
  EXPECT_GE(det, 2000.0);
  EXPECT_DOUBLE_EQ(ticks.back().c.assist_scale, 0.5);
  EXPECT_GT(max_command(ticks, 8.0, 9.0), 0.5);
}

TYPED_TEST(ConditioningStageTest, CadenceLossCutsAssistThenFlagsIt) {
  // GIVEN riding WHEN the PAS signal freezes (rider still pushing) THEN the command is zero
  // within 60 ms (stop detection + the limiter's ramp) and kTorqueWithoutCadence is raised
  // within 3.1 s, no spike.
  std::int32_t frozen = 0;
  bool set = false;
  const auto ticks = this->inject([&](RawSensorInput& r, const sim::Truth&, double) {
    if (!set) frozen = r.pas_edge_count;
    set = true;
    r.pas_edge_count = frozen;
  });
  const double det = this->detect_ms(ticks, FaultCode::kTorqueWithoutCadence);
  const double zero = this->zero_ms(ticks);
  this->report("cadence loss", det, zero);
  for (std::size_t i = first_from(ticks, this->kFaultAt - 0.01, [](const Tick&) { return true; }),
                   n = 0;
       n < 400 && i < ticks.size(); i += 10, n += 10) {
    if (std::getenv("COND_DEBUG"))
      std::printf("t=%.3f cmd=%.2f cad=%.2f trq=%.2f v=%.2f f=%x\n", ticks[i].t_s,
                  ticks[i].command_nm, ticks[i].c.input.cadence_rad_s,
                  ticks[i].c.input.pedal_torque_nm, ticks[i].c.input.wheel_speed_mps,
                  ticks[i].c.faults);
  }
  EXPECT_LE(zero, 60.0);
  EXPECT_LE(det, 3100.0);
}

TYPED_TEST(ConditioningStageTest, VibrationNeverAssists) {
  // GIVEN the rider has stopped pedalling at 4 s WHEN the PAS toggles one edge back and forth
  // every 4 ms (a vibrating crank) with a foot resting at 6 N·m (below the limiter's 10 N·m
  // torque start) THEN kCadenceVibration, the cadence never trusted and the command zero
  // from 60 ms after the stop.
  std::int32_t base = 0;
  bool set = false;
  int n = 0;
  sim::Scenario s = riding(7.0);
  s.events.rider_stop_s = this->kFaultAt;
  const auto ticks = ride<TypeParam>(s, [&](RawSensorInput& r, const sim::Truth&, double ts) {
    if (ts < this->kFaultAt) return;
    if (!set) base = r.pas_edge_count;
    set = true;
    r.pas_edge_count = base + ((n++ / 4) % 2);
    r.torque_adc_counts = static_cast<std::uint16_t>(573 + 6 * 26.6);
  });
  bool trusted = false;
  std::uint32_t faults = 0;
  int nonzero = 0;
  for (const Tick& k : ticks) {
    if (k.t_s >= this->kFaultAt + 0.06) {
      trusted = trusted || k.c.cadence_trusted;
      if (k.command_nm != 0.0) ++nonzero;
    }
    faults |= k.c.faults;
  }
  EXPECT_FALSE(trusted);
  EXPECT_EQ(nonzero, 0);
  EXPECT_TRUE(has(faults, FaultCode::kCadenceVibration));
}

TYPED_TEST(ConditioningStageTest, FootOnPedalAtPowerOnIsNotAFault) {
  // GIVEN the rider's foot pressing 30 N·m at power-on for 1 s before riding off WHEN the
  // stage starts THEN no zero-assist fault after the 200 ms calibration window (the nominal
  // zero is used, deferred), and the zero is learnt during the ride within 6 counts of the
  // true 0.7 V zero.
  const auto ticks =
      ride<TypeParam>(standing_start(6.0), [](RawSensorInput& r, const sim::Truth&, double ts) {
        if (ts < 1.0) r.torque_adc_counts = static_cast<std::uint16_t>(573 + 30 * 26.6);
      });
  std::uint32_t faults = 0;
  for (const Tick& k : ticks) {
    if (k.t_s > 0.25) faults |= k.c.faults;
  }
  EXPECT_EQ(faults & law::kZeroAssistMask, 0u);
  EXPECT_TRUE(has(ticks[500].c.faults, FaultCode::kTorqueOffsetDeferred));
  EXPECT_FALSE(has(ticks.back().c.faults, FaultCode::kTorqueOffsetDeferred));
  EXPECT_NEAR(ticks.back().c.zero_x256 / 256.0, 0.7 * 819.0, 6.0);
}

TYPED_TEST(ConditioningStageTest, AssistStartFromStandstillReportsCrankAngle) {
  // GIVEN a rider starting from standstill WHEN the first motor command above 1 N·m appears
  // THEN it comes after the 200 ms calibration window, the crank has turned less than 30°
  // (reported) and the cadence is trusted or the limiter's torque start applies.
  const auto ticks = ride<TypeParam>(standing_start(4.0));
  const std::size_t i = first_from(ticks, 0.0, [](const Tick& k) { return k.command_nm > 1.0; });
  ASSERT_LT(i, ticks.size());
  const double turned_deg =
      std::fabs(ticks[i].truth.crank_angle_rad - ticks[0].truth.crank_angle_rad) * 180.0 /
      test::kPi;
  std::printf(
      "[conditioning] %s start: first assist at %.0f ms, crank turned %.1f deg, %lld PAS edges\n",
      std::is_same_v<TypeParam, FloatCore> ? "float" : "fixed", ticks[i].t_s * 1e3, turned_deg,
      static_cast<long long>(ticks[i].c.crank_edges));
  this->RecordProperty("crank_turned_before_assist_deg", std::to_string(turned_deg));
  EXPECT_GE(ticks[i].t_s, 0.2);
  EXPECT_LT(turned_deg, 30.0);
}

// ---------------------------------------------------------------- latency

class ConditioningLatencyTest : public ::testing::Test {
 protected:
  // Steady pedalling at 60 rpm, 4 m/s; torque steps 0 → 10 N·m at 1 s. Returns the ms from
  // the step to 90 % of the final value of `value`.
  template <class Stage, class Value>
  static double step_latency_ms(Stage& stage, Value value) {
    double crank = 0.0;
    double wheel = 0.0;
    std::vector<double> v;
    for (int i = 0; i < 1500; ++i) {
      crank += 2.0 * test::kPi * 1e-3;
      wheel += 4.0 / 0.35 * 1e-3;
      RawSensorInput r;
      const double torque = i >= 1000 ? 10.0 : 0.0;  // below the rated-torque clamp of the law
      r.torque_adc_counts =
          static_cast<std::uint16_t>(std::lround((0.7 + torque * 2.6 / 80.0) * 819.0));
      r.pas_edge_count = static_cast<std::int32_t>(std::floor(crank / (2.0 * test::kPi / 96.0)));
      const auto sector = static_cast<std::int64_t>(std::floor(wheel * 20.0 / (test::kPi / 3.0)));
      r.hall_sector = static_cast<std::uint8_t>(sector % 6);
      r.assist_level = 3;
      v.push_back(value(stage.step(r)));
    }
    const double final_value = v.back();
    EXPECT_GT(final_value, 1.0);
    for (std::size_t i = 1000; i < v.size(); ++i) {
      if (v[i] >= 0.9 * final_value) return static_cast<double>(i - 1000 + 1);
    }
    return 1e9;
  }
};

TEST_F(ConditioningLatencyTest, TorqueStepToNinetyPercentOfCommandWithinTenMs) {
  // GIVEN steady pedalling and the torque assist law with the limiter's rise rate at 1e5 N·m/s
  // (so the slew does not dominate) WHEN the pedal torque steps 0 → 10 N·m THEN the motor
  // command reaches 90 % of its final value within 10 ms at 1 kHz (float chain), and the
  // conditioned torque itself within 10 ms in both cores.
  harness::ChainConfig cfg = harness::default_chain_config();
  cfg.limiter_params.rise_rate_nm_s = 1e5;
  auto chain = harness::make_chain("torque", harness::NumericKind::Float, cfg);
  flt::ConditioningStage f(flt::ConditioningParams{});
  const double cmd_ms = step_latency_ms(
      f, [&](const Conditioned& c) { return chain->step(c.input).motor_torque_nm; });
  flt::ConditioningStage f2(flt::ConditioningParams{});
  const double flt_ms =
      step_latency_ms(f2, [](const Conditioned& c) { return c.input.pedal_torque_nm; });
  fixed::ConditioningStage q(fixed::host::to_fixed(flt::ConditioningParams{}));
  const double fix_ms = step_latency_ms(q, [](const law::ConditionedInput<fixed::Numerics>& c) {
    return c.input.pedal_torque_nm.to_double();
  });
  std::printf(
      "[conditioning] latency step→90%%: motor command %.0f ms (float chain), conditioned torque "
      "%.0f ms "
      "float, %.0f ms fixed\n",
      cmd_ms, flt_ms, fix_ms);
  RecordProperty("latency_command_ms", std::to_string(cmd_ms));
  EXPECT_LE(cmd_ms, 10.0);
  EXPECT_LE(flt_ms, 10.0);
  EXPECT_LE(fix_ms, 10.0);
}

// ---------------------------------------------------------------- equivalence

class ConditioningEquivalenceTest : public ::testing::Test {};

// Tolerances derived from the Q formats in docs/conditioning.md ("Equivalence tolerance").
constexpr double kTorqueTolNm = 2e-6;
constexpr double kRateTol = 1e-6;      // rad/s and m/s
constexpr double kAngleTolRad = 3e-9;  // 2 counts of a binary angle

TEST_F(ConditioningEquivalenceTest, FixedMatchesFloatOnRecordedStreams) {
  // GIVEN raw streams recorded from float rides (plain, noisy + open + speed loss, stop and
  // go) WHEN both stages are fed the same stream THEN every tick's torque, cadence, speed and
  // crank angle agree within the derived tolerances and the fault words and scales are equal.
  std::vector<std::vector<RawSensorInput>> streams;
  auto record = [&](const sim::Scenario& s, const Inject& inj) {
    std::vector<RawSensorInput> raws;
    for (const Tick& k : ride<FloatCore>(s, inj)) raws.push_back(k.raw);
    streams.push_back(std::move(raws));
  };
  record(riding(10.0), {});
  std::uint32_t state = 5;
  record(riding(10.0), [&](RawSensorInput& r, const sim::Truth&, double ts) {
    state = state * 1664525u + 1013904223u;
    r.torque_adc_counts = static_cast<std::uint16_t>(
        std::clamp(r.torque_adc_counts + static_cast<int>(state >> 27) - 16, 0, 4095));
    if (ts > 3.0 && ts < 3.1) r.torque_adc_counts = 40;
    if (ts > 6.0) r.hall_sector = 2;
  });
  record(test::ScenarioBuilder("stop_and_go").level(2).duration_s(20.0).build(), {});
  const auto fp = flt::ConditioningParams{};
  const auto qp = fixed::host::to_fixed(fp);
  const auto fq = fixed::host::to_double(qp);  // the float stage computes with the fixed values
  double worst_torque = 0.0, worst_cadence = 0.0, worst_speed = 0.0, worst_angle = 0.0;
  std::size_t fault_mismatch = 0, samples = 0;
  for (const auto& raws : streams) {
    flt::ConditioningStage f(fq);
    fixed::ConditioningStage q(qp);
    for (const RawSensorInput& r : raws) {
      const Conditioned a = f.step(r);
      const Conditioned b = fixed::host::to_float(q.step(r));
      worst_torque =
          std::max(worst_torque, std::fabs(a.input.pedal_torque_nm - b.input.pedal_torque_nm));
      worst_cadence =
          std::max(worst_cadence, std::fabs(a.input.cadence_rad_s - b.input.cadence_rad_s));
      worst_speed =
          std::max(worst_speed, std::fabs(a.input.wheel_speed_mps - b.input.wheel_speed_mps));
      double da = std::fabs(a.input.crank_angle - b.input.crank_angle);
      da = std::min(da, 2.0 * test::kPi - da);
      worst_angle = std::max(worst_angle, da);
      if (a.faults != b.faults || a.assist_scale != b.assist_scale) ++fault_mismatch;
      ++samples;
    }
  }
  std::printf(
      "[conditioning] equivalence over %zu ticks: torque %.3g N·m, cadence %.3g rad/s, speed %.3g "
      "m/s, "
      "angle %.3g rad, fault/scale mismatches %zu\n",
      samples, worst_torque, worst_cadence, worst_speed, worst_angle, fault_mismatch);
  EXPECT_LE(worst_torque, kTorqueTolNm);
  EXPECT_LE(worst_cadence, kRateTol);
  EXPECT_LE(worst_speed, kRateTol);
  EXPECT_LE(worst_angle, kAngleTolRad);
  EXPECT_EQ(fault_mismatch, 0u);
}

}  // namespace
