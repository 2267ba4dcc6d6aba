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
#include "ebike/float/conditioning/torque_sensor.hpp"
#include "ebike/harness/chain.hpp"
#include "ebike/law/conditioning.hpp"
#include "scenario_builders.hpp"

namespace {

using namespace ebike;
using law::FaultCode;
using law::RawSensorInput;
using Conditioned = law::ConditionedInput<flt::Numerics>;

bool has(std::uint32_t faults, FaultCode c) { return (faults & law::fault_bit(c)) != 0u; }

// The simulator's torque sensor (Ho's, straight into a 12-bit 3.3 V ADC) and the stage's
// parameters derived from the same description: the counts are passed through as they are.
const flt::TorqueSensorSpec kSimSensor = flt::ho_lab_torque_sensor();
flt::ConditioningParams sim_conditioning() {
  flt::ConditioningParams p;
  EXPECT_TRUE(flt::apply_torque_sensor(kSimSensor, p));
  return p;
}
// ADC counts of the simulated sensor at a torque (its nominal line).
std::uint16_t sim_counts(double torque_nm) {
  return static_cast<std::uint16_t>(kSimSensor.counts(kSimSensor.volts_at(torque_nm)));
}
// Counts per N·m of the simulated sensor (≈ 40.3).
double sim_counts_per_nm() { return kSimSensor.counts_per_volt() * kSimSensor.gain_v_per_nm; }

// The simulator's frame as the stage reads it.
RawSensorInput to_raw(const sim::SensorFrame& f) {
  RawSensorInput r;
  r.dt_us = static_cast<std::uint32_t>(std::lround(f.dt_s * 1e6));
  r.torque_adc_counts = static_cast<std::uint16_t>(f.torque_adc_counts);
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
std::vector<Tick> ride(const sim::Scenario& scenario, const Inject& inject = {},
                       const flt::ConditioningParams& params = sim_conditioning()) {
  harness::ChainConfig cfg = test::config_for(scenario);
  auto chain = harness::make_chain("torque", Core::kind, cfg);
  typename Core::Stage stage(Core::params(params));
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

// Steady pedalling at 60 rpm and 4 m/s without the simulator, read through the product's
// front end (flt::product_torque_sensor, the ConditioningParams defaults): the simulator
// models Ho's direct 3.3 V ADC, which cannot read between the sensor's top and a short.
// volts(t_s, crank_rad): the sensor's output. Torque law + limiter, × the assist scale.
template <class Core>
std::vector<Tick> product_ride(double duration_s,
                               const std::function<double(double, double)>& volts) {
  const flt::TorqueSensorSpec spec = flt::product_torque_sensor();
  auto chain = harness::make_chain("torque", Core::kind, harness::default_chain_config());
  typename Core::Stage stage(Core::params(flt::ConditioningParams{}));
  std::vector<Tick> ticks;
  const auto n = static_cast<int>(std::lround(duration_s * 1e3));
  for (int i = 0; i < n; ++i) {
    Tick k;
    k.t_s = static_cast<double>(i) * 1e-3;
    const double crank_rad = 2.0 * test::kPi * k.t_s;
    const double wheel_rad = 4.0 / 0.35 * k.t_s;
    k.raw.torque_adc_counts = static_cast<std::uint16_t>(spec.counts(volts(k.t_s, crank_rad)));
    k.raw.pas_edge_count =
        static_cast<std::int32_t>(std::floor(crank_rad / (2.0 * test::kPi / 96.0)));
    const auto sector = static_cast<std::int64_t>(std::floor(wheel_rad * 20.0 / (test::kPi / 3.0)));
    k.raw.hall_sector = static_cast<std::uint8_t>(sector % 6);
    k.raw.assist_level = 3;
    k.c = Core::out(stage.step(k.raw));
    k.command_nm = chain->step(k.c.input).motor_torque_nm * k.c.assist_scale;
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
// Cruising at v (hold-speed rider from v).
sim::Scenario cruise(double v_mps, double duration_s) {
  return test::ScenarioBuilder("flat")
      .level(3)
      .duration_s(duration_s)
      .seed(7)
      .initial_speed_mps(v_mps)
      .hold_speed_mps(v_mps)
      .build();
}
// The stage's parameters with the limp speed bound of the simulated bike's one gear: wheel
// turns per crank turn = 1 / crank_to_wheel_torque_ratio (44/14).
flt::ConditioningParams sim_bike_gear() {
  flt::ConditioningParams p = sim_conditioning();
  p.max_wheel_per_crank = 1.0 / riding().bike.crank_to_wheel_torque_ratio;
  return p;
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
  std::vector<Tick> inject(const Inject& f, double duration_s = 9.0, double margin_nm = 0.5,
                           const flt::ConditioningParams& params = sim_conditioning(),
                           const sim::Scenario* scenario = nullptr) {
    const sim::Scenario s = scenario != nullptr ? *scenario : riding(duration_s);
    const std::vector<Tick> ticks = ride<Core>(
        s,
        [&](RawSensorInput& r, const sim::Truth& t, double ts) {
          if (ts >= kFaultAt) f(r, t, ts);
        },
        params);
    const std::vector<Tick> clean = ride<Core>(s, {}, params);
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
  // GIVEN riding assisted WHEN the signal shorts to the supply (the ADC's full scale, 4095)
  // THEN kTorqueShort within 3 ms, command zero within 30 ms, no spike (the full-scale reading
  // never reaches the law; on this direct 3.3 V ADC full scale is the short, see
  // apply_torque_sensor).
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
  const int noise_counts = static_cast<int>(std::lround(1.5 * sim_counts_per_nm()));
  const int spike_counts = static_cast<int>(std::lround(40.0 * sim_counts_per_nm()));
  const auto ticks = this->inject(
      [&](RawSensorInput& r, const sim::Truth&, double) {
        state = state * 1664525u + 1013904223u;
        int add = static_cast<int>(state >> 25) % (2 * noise_counts + 1) - noise_counts;
        if (++n % 97 == 0) add += spike_counts;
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
  // GIVEN steady pedalling on the product's front end (5 V sensor, 3.3/5 divider, 3.3 V ADC)
  // WHEN the sensor reads above its top point (3.45 V, beyond 80 N·m, below the 3.5 V short)
  // THEN kTorqueSaturated on the first tick with the torque clamped to 80 N·m, AND a reading
  // saturated over whole turns ends as kTorqueStuck (zero); the command never rises faster
  // than the limiter's 50 N·m/s (the reading says > 80 N·m: more assist is right, bounded).
  const flt::TorqueSensorSpec spec = flt::product_torque_sensor();
  const auto ticks = product_ride<TypeParam>(11.0, [&](double t_s, double crank_rad) {
    return t_s >= this->kFaultAt ? 3.45 : spec.volts_at(30.0 + 10.0 * std::sin(2.0 * crank_rad));
  });
  for (std::size_t i = 1; i < ticks.size(); ++i) {
    EXPECT_LE(ticks[i].command_nm - ticks[i - 1].command_nm,
              50.0 * 1e-3 + 1e-9);  // the limiter's rise rate
  }
  EXPECT_GT(max_command(ticks, this->kFaultAt - 1.0, this->kFaultAt), 1.0);
  const double det = this->detect_ms(ticks, FaultCode::kTorqueSaturated);
  const double stuck = this->detect_ms(ticks, FaultCode::kTorqueStuck);
  this->report("saturated", det, this->zero_ms(ticks));
  EXPECT_LE(det, 2.0);
  for (const Tick& k : ticks) EXPECT_LE(k.c.input.pedal_torque_nm, 80.0 + 1e-6);
  EXPECT_LE(stuck, 5000.0);
  EXPECT_EQ(ticks.back().command_nm, 0.0);
}

TYPED_TEST(ConditioningStageTest, SpeedLossGivesLimpWithinThreeSeconds) {
  // GIVEN riding at 20 km/h with max_wheel_per_crank set to the simulated bike's one gear
  // (44/14) WHEN the Hall signal freezes THEN kWheelSpeedLost within 2.6 s (2 s + the 0.5 s
  // stop timeout), assist scale 0.5 and assist continues (limp: the chain bound is about the
  // true speed, below the fade band), no spike.
  std::uint8_t frozen = law::kNoHallSector;
  const auto ticks = this->inject(
      [&frozen](RawSensorInput& r, const sim::Truth&, double) {
        if (frozen == law::kNoHallSector) frozen = r.hall_sector;
        r.hall_sector = frozen;
      },
      9.0, 0.5, sim_bike_gear());
  const double det = this->detect_ms(ticks, FaultCode::kWheelSpeedLost);
  this->report("speed loss", det, this->zero_ms(ticks));
  EXPECT_LE(det, 2600.0);
  EXPECT_GE(det, 2000.0);
  EXPECT_DOUBLE_EQ(ticks.back().c.assist_scale, 0.5);
  EXPECT_GT(max_command(ticks, 8.0, 9.0), 0.5);
}

TYPED_TEST(ConditioningStageTest, SpeedLossAt24KmhFadesAsOverSpeed) {
  // GIVEN cruising at 24 km/h (inside the limiter's 23–25 km/h fade band) with the default
  // max_wheel_per_crank = 4 WHEN the Hall signal freezes THEN the limiter is handed the chain
  // bound cadence × 4 × 0.35 m, which is ≥ the true speed on every bounded tick and, on this
  // 44/14 bike, 4 × 14/44 = 1.27 × 24 = 30.5 km/h > 25: the command never exceeds the
  // fault-free one (no spike) and is zero from 0.5 s after the loss (over speed); the bound
  // takes over within 20 ms (the Hall stop timeout at 24 km/h is 4 edge periods ≈ 11 ms).
  const sim::Scenario s = cruise(24.0 / 3.6, 7.0);
  std::uint8_t frozen = law::kNoHallSector;
  const auto ticks = this->inject(
      [&frozen](RawSensorInput& r, const sim::Truth&, double) {
        if (frozen == law::kNoHallSector) frozen = r.hall_sector;
        r.hall_sector = frozen;
      },
      7.0, 0.05, flt::ConditioningParams{}, &s);
  const std::size_t bounded =
      first_from(ticks, this->kFaultAt, [](const Tick& k) { return k.c.speed_bounded; });
  ASSERT_LT(bounded, ticks.size());
  EXPECT_LE(ticks[bounded].t_s - this->kFaultAt, 0.020);
  for (std::size_t i = bounded; i < ticks.size(); ++i) {
    EXPECT_TRUE(ticks[i].c.speed_bounded) << "at " << ticks[i].t_s;
    EXPECT_GE(ticks[i].c.input.wheel_speed_mps, ticks[i].truth.speed_mps) << "at " << ticks[i].t_s;
  }
  EXPECT_DOUBLE_EQ(max_command(ticks, this->kFaultAt + 0.5, 8.0), 0.0);
  EXPECT_GT(max_command(ticks, this->kFaultAt - 1.0, this->kFaultAt), 1.0);
  EXPECT_LE(this->detect_ms(ticks, FaultCode::kWheelSpeedLost), 2600.0);
}

TYPED_TEST(ConditioningStageTest, SpeedLossWithoutCadenceIsZeroAssist) {
  // GIVEN the Hall signal frozen from 4 s (limp from ≈ 6 s) WHEN the PAS signal also freezes at
  // 7 s THEN nothing bounds the speed any more: assist scale 0 from the PAS stop on (no walk
  // assist or torque start on an unknown speed), and the command ends at zero, no spike.
  std::uint8_t frozen_hall = law::kNoHallSector;
  std::int32_t frozen_pas = 0;
  bool pas_set = false;
  const auto ticks = this->inject(
      [&](RawSensorInput& r, const sim::Truth&, double ts) {
        if (frozen_hall == law::kNoHallSector) frozen_hall = r.hall_sector;
        r.hall_sector = frozen_hall;
        if (ts < 7.0) return;
        if (!pas_set) frozen_pas = r.pas_edge_count;
        pas_set = true;
        r.pas_edge_count = frozen_pas;
      },
      9.0, 0.5, sim_bike_gear());
  const std::size_t before_pas = first_from(ticks, 6.9, [](const Tick&) { return true; });
  ASSERT_LT(before_pas, ticks.size());
  EXPECT_TRUE(has(ticks[before_pas].c.faults, FaultCode::kWheelSpeedLost));
  for (const Tick& k : ticks) {
    if (k.t_s >= 7.1) {
      EXPECT_EQ(k.c.assist_scale, 0.0) << "at " << k.t_s;
    }
  }
  EXPECT_EQ(ticks.back().command_nm, 0.0);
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
    r.torque_adc_counts = sim_counts(6.0);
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
  // zero is used, deferred), and the zero is learnt during the ride within 7.3 mV of the
  // true 0.7 V zero (7.3 mV: the minimum's noise bias of ≈ 2σ = 6 mV and one count).
  const auto ticks =
      ride<TypeParam>(standing_start(6.0), [](RawSensorInput& r, const sim::Truth&, double ts) {
        if (ts < 1.0) r.torque_adc_counts = sim_counts(30.0);
      });
  std::uint32_t faults = 0;
  for (const Tick& k : ticks) {
    if (k.t_s > 0.25) faults |= k.c.faults;
  }
  EXPECT_EQ(faults & law::kZeroAssistMask, 0u);
  EXPECT_TRUE(has(ticks[500].c.faults, FaultCode::kTorqueOffsetDeferred));
  EXPECT_FALSE(has(ticks.back().c.faults, FaultCode::kTorqueOffsetDeferred));
  EXPECT_NEAR(ticks.back().c.zero_x256 / 256.0, 0.7 * kSimSensor.counts_per_volt(),
              0.0073 * kSimSensor.counts_per_volt());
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

// ---------------------------------------------------------------- crank angle

// Crank angle from synthetic PAS edges at 1 kHz: crank from angle 0 (so the power-on edge cell
// starts at the true 0), cadence ω(t) rad/s. Returns the worst error of the reported angle
// against the truth, wrapped to (−π, π], once the cadence is trusted; signed: reported − true.
struct AngleError {
  double most_ahead_rad = -1e9;
  double most_behind_rad = 1e9;
};
template <class Core>
AngleError crank_angle_error(const flt::ConditioningParams& params,
                             const std::function<double(double)>& omega, double duration_s,
                             bool absolute = false) {
  typename Core::Stage stage(Core::params(params));
  double crank = 0.0;
  AngleError e;
  const auto n = static_cast<int>(std::lround(duration_s * 1e3));
  for (int i = 0; i < n; ++i) {
    const double t_s = static_cast<double>(i) * 1e-3;
    crank += omega(t_s) * 1e-3;
    RawSensorInput r;
    r.torque_adc_counts = static_cast<std::uint16_t>(params.nominal_zero_counts);
    r.pas_edge_count = static_cast<std::int32_t>(std::floor(crank / (2.0 * test::kPi / 96.0)));
    r.hall_sector = static_cast<std::uint8_t>(i / 20 % 6);  // some wheel motion
    if (absolute) {
      const auto c = static_cast<std::int64_t>(std::floor(crank / (2.0 * test::kPi) * 4096.0));
      r.crank_abs_counts = static_cast<std::uint16_t>((c + params.crank_abs_zero_counts) % 4096);
      r.pas_edge_count = 0;  // the PAS plays no part
    }
    const Conditioned c = Core::out(stage.step(r));
    if (!absolute && !c.cadence_trusted) continue;
    double d = std::remainder(c.input.crank_angle - crank, 2.0 * test::kPi);
    e.most_ahead_rad = std::max(e.most_ahead_rad, d);
    e.most_behind_rad = std::min(e.most_behind_rad, d);
  }
  return e;
}

TYPED_TEST(ConditioningStageTest, CrankAngleInterpolationErrorIsBoundedAtSteadyCadence) {
  // GIVEN steady pedalling at 40, 60 and 90 rpm (96 PAS edges per turn, 1 kHz) WHEN the angle
  // is interpolated between edges from the last 4-edge period THEN it is within 2·ω·dt of the
  // truth (edge time-stamps late by < 1 tick: lag < ω·dt; the 4-edge period off by < dt/4:
  // ≤ ω·dt/4 either way; docs/conditioning.md), far inside the [0, 3.75°) lag of the edge
  // cell alone, which the same ride shows without interpolation.
  const double dt = 1e-3;
  const double edge = 2.0 * test::kPi / 96.0;
  for (const double rpm : {40.0, 60.0, 90.0}) {
    const double w = rpm * 2.0 * test::kPi / 60.0;
    const AngleError on = crank_angle_error<TypeParam>(
        sim_conditioning(), [w](double) { return w; }, 3.0);
    flt::ConditioningParams off_params = sim_conditioning();
    off_params.crank_interpolate = false;
    const AngleError off = crank_angle_error<TypeParam>(
        off_params, [w](double) { return w; }, 3.0);
    std::printf(
        "[conditioning] %s crank angle at %.0f rpm: interpolated %+.3f..%+.3f deg (bound "
        "±%.3f), edge cell %+.3f..%+.3f deg\n",
        std::is_same_v<TypeParam, FloatCore> ? "float" : "fixed", rpm,
        on.most_behind_rad * 180.0 / test::kPi, on.most_ahead_rad * 180.0 / test::kPi,
        2.0 * w * dt * 180.0 / test::kPi, off.most_behind_rad * 180.0 / test::kPi,
        off.most_ahead_rad * 180.0 / test::kPi);
    EXPECT_LE(on.most_ahead_rad, 2.0 * w * dt) << rpm << " rpm";
    EXPECT_GE(on.most_behind_rad, -2.0 * w * dt) << rpm << " rpm";
    // Without interpolation: behind by [0, 1 edge) (+ the tick the edge is seen late).
    EXPECT_LE(off.most_ahead_rad, 1e-9);
    EXPECT_GE(off.most_behind_rad, -(edge + w * dt));
    EXPECT_LT(off.most_behind_rad, -0.5 * edge) << "the cell alone lags by most of an edge";
  }
}

TYPED_TEST(ConditioningStageTest, CrankAngleInterpolationNeverPassesAnEdge) {
  // GIVEN a rider whose cadence swings 30 ↔ 110 rpm at 1 Hz (no steady period to trust)
  // WHEN interpolated THEN the angle is never ahead by a whole edge (it stops at the next edge
  // until that edge arrives) nor behind by more than an edge plus one tick of motion.
  const double edge = 2.0 * test::kPi / 96.0;
  const double w_max = 110.0 * 2.0 * test::kPi / 60.0;
  const AngleError e = crank_angle_error<TypeParam>(
      sim_conditioning(),
      [](double t) {
        return (70.0 + 40.0 * std::sin(2.0 * test::kPi * t)) * 2.0 * test::kPi / 60.0;
      },
      4.0);
  EXPECT_LT(e.most_ahead_rad, edge);
  EXPECT_GT(e.most_behind_rad, -(edge + w_max * 1e-3));
}

TYPED_TEST(ConditioningStageTest, AbsoluteCrankSensorGivesTheAngleFromTdc) {
  // GIVEN an absolute crank sensor of 4096 counts per turn reading 1000 at TDC, fitted in the
  // parameters, and a dead PAS WHEN the crank turns at 60 rpm THEN the angle is the sensor's,
  // from TDC: behind the truth by [0, 1 count) = [0, 0.088°).
  flt::ConditioningParams p = sim_conditioning();
  p.crank_abs_counts_per_rev = 4096;
  p.crank_abs_zero_counts = 1000;
  const AngleError e = crank_angle_error<TypeParam>(
      p, [](double) { return 2.0 * test::kPi; }, 2.0, true);
  EXPECT_LE(e.most_ahead_rad, 3e-9);  // the fixed core's 2^-32-turn rounding
  EXPECT_GE(e.most_behind_rad, -2.0 * test::kPi / 4096.0 - 3e-9);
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
      r.torque_adc_counts = static_cast<std::uint16_t>(
          flt::product_torque_sensor().counts(flt::product_torque_sensor().volts_at(torque)));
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
  const auto fp = sim_conditioning();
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

TEST_F(ConditioningEquivalenceTest, AbsoluteCrankAngleMatches) {
  // GIVEN an absolute crank sensor of 3600 counts per turn (zero 1000; not a power of two, so the
  // fixed core's quotient is rounded) turning at 75 rpm WHEN
  // both stages read the same stream THEN the angles agree within kAngleTolRad: the fixed core
  // rounds count/3600 of a turn to 2^-32 turn (0.5 count = 7.3e-10 rad), the float one is
  // exact to ~1e-16.
  flt::ConditioningParams fp = sim_conditioning();
  fp.crank_abs_counts_per_rev = 3600;
  fp.crank_abs_zero_counts = 1000;
  const auto qp = fixed::host::to_fixed(fp);
  flt::ConditioningStage f(fixed::host::to_double(qp));
  fixed::ConditioningStage q(qp);
  double worst = 0.0;
  for (int i = 0; i < 3000; ++i) {
    RawSensorInput r;
    r.torque_adc_counts = static_cast<std::uint16_t>(fp.nominal_zero_counts);
    r.crank_abs_counts = static_cast<std::uint16_t>((1000 + i * 3600 * 75 / 60 / 1000) % 3600);
    const Conditioned a = f.step(r);
    const Conditioned b = fixed::host::to_float(q.step(r));
    double da = std::fabs(a.input.crank_angle - b.input.crank_angle);
    worst = std::max(worst, std::min(da, 2.0 * test::kPi - da));
  }
  std::printf("[conditioning] absolute crank angle equivalence: %.3g rad\n", worst);
  EXPECT_LE(worst, kAngleTolRad);
}

}  // namespace
