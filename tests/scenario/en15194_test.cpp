// EN 15194 clauses of the safety limiter in the full closed-loop simulator (bike, hub motor,
// rider, ADC torque sensor, quadrature PAS, Hall wheel sensor), float and fixed chains.
//
// Conventions
// - Each scenario starts from a preset file (core_float/scenarios/) and is changed in code with
//   ScenarioBuilder (tests/support/scenario_builders.hpp); 1 kHz, a few seconds each.
// - "command" is the chain's output (what the limiter lets through to the motor); "motor
//   torque" is the simulated motor's actual torque after its lag.
// - Measured figures are printed as "[en15194] ..." lines; docs/safety.md "Scenario tests"
//   quotes them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <ostream>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "ebike/harness/chain.hpp"
#include "scenario_builders.hpp"

namespace ebike::test {
namespace {

using harness::NumericKind;
using law::LimiterState;
using law::SafetyFault;

struct Case {
  NumericKind kind;
  std::string_view law;
};

// gtest prints a failing parameter with this instead of its bytes.
void PrintTo(const Case& c, std::ostream* os) { *os << harness::to_string(c.kind) << "/" << c.law; }

std::string case_name(const ::testing::TestParamInfo<Case>& info) {
  return std::string(harness::to_string(info.param.kind)) + "_" + std::string(info.param.law);
}

std::string kind_name(const ::testing::TestParamInfo<Case>& info) {
  return std::string(harness::to_string(info.param.kind));
}

class En15194Test : public ::testing::TestWithParam<Case> {
 protected:
  [[nodiscard]] NumericKind kind() const { return GetParam().kind; }
  [[nodiscard]] std::string_view law() const { return GetParam().law; }
  [[nodiscard]] std::string tag() const {
    return std::string(harness::to_string(kind())) + "/" + std::string(law());
  }

  [[nodiscard]] std::unique_ptr<harness::Chain> chain(const harness::ChainConfig& config,
                                                      std::string_view law_name) const {
    auto c = harness::make_chain(law_name, kind(), config);
    if (!c) ADD_FAILURE() << "no law " << law_name;
    return c;
  }
  [[nodiscard]] std::unique_ptr<harness::Chain> chain(const harness::ChainConfig& config) const {
    return chain(config, law());
  }
};

// Law-independent clauses: one law chosen by the test, both numerics.
class En15194KindTest : public En15194Test {};

// ---------------------------------------------------------------- shared checks

bool is(SafetyFault faults, SafetyFault bit) { return law::any_of(faults, bit); }

// The first tick z in [from, to] from which the command is zero on every tick up to `to`.
std::size_t zero_from(const std::vector<RideTick>& ticks, std::size_t from, std::size_t to) {
  std::size_t z = to;
  while (z > from && ticks[z - 1].output.motor_torque_nm == 0.0) --z;
  return z;
}

double max_command_in(const std::vector<RideTick>& ticks, std::size_t from, std::size_t to) {
  double m = 0.0;
  for (std::size_t i = from; i < to && i < ticks.size(); ++i)
    m = std::max(m, ticks[i].output.motor_torque_nm);
  return m;
}

// The limiter's defaults (law/safety.hpp), restated for the assertions.
constexpr double kRiseRateNmS = 50.0;
constexpr double kFallRateNmS = 100.0;
constexpr double kDt = 1e-3;
// Fixed chain: a slew step differs from float by ≤ 0.5 LSB + rate·Δdt (docs/safety.md).
constexpr double kSlewTolNm = 1e-6;

// ---------------------------------------------------------------- 1. pedalling forward only

TEST_P(En15194Test, PauseCutsAssistAndResumingRestartsIt) {
  // GIVEN a rider holding 20 km/h at level 3 WHEN the rider pauses (crank still, no torque) from 1.0 to 2.0 s THEN the command reaches zero within 0.5 m and stays zero for the whole pause, and assist comes back once pedalling resumes
  const sim::Scenario s = ScenarioBuilder("stop_and_go")
                              .duration_s(3.0)
                              .initial_speed_mps(5.558)
                              .hold_speed_mps(5.558)
                              .level(3)
                              .pause(1.0, 2.0)
                              .build();
  auto c = chain(config_for(s));
  const auto ticks = ride(s, *c);
  const std::size_t on = tick_at(ticks, 1.0);
  const std::size_t off = tick_at(ticks, 2.0);
  ASSERT_GT(max_command_in(ticks, on - 200, on), 0.5) << "assisting before the pause";
  const std::size_t zero = zero_from(ticks, on, off);
  ASSERT_LT(zero, off) << "zero before the pause ends";
  const double zero_m = ticks[zero].before.distance_m - ticks[on].before.distance_m;
  EXPECT_LE(zero_m, 0.5) << "zero from here to the end of the pause";
  EXPECT_GT(max_command_in(ticks, off, ticks.size()), 0.5) << "assist after pedalling resumes";
  std::printf("[en15194] pause %s: command zero %.3f m (%.0f ms) after the pause began\n",
              tag().c_str(), zero_m, 1e3 * (ticks[zero].before.time_s - 1.0));
}

TEST_P(En15194Test, BackpedallingGivesNoAssist) {
  // GIVEN a rider holding 20 km/h at level 3 WHEN the rider pedals backwards (−3 rad/s) from 1.0 to 2.0 s THEN the PAS reads a negative cadence, the command reaches zero within 0.5 m and stays zero while backpedalling
  const sim::Scenario s = ScenarioBuilder("stop_and_go")
                              .duration_s(2.2)
                              .initial_speed_mps(5.558)
                              .hold_speed_mps(5.558)
                              .level(3)
                              .backpedal(1.0, 2.0)
                              .build();
  auto c = chain(config_for(s));
  const auto ticks = ride(s, *c);
  const std::size_t on = tick_at(ticks, 1.0);
  const std::size_t off = tick_at(ticks, 2.0);
  ASSERT_GT(max_command_in(ticks, on - 200, on), 0.5) << "assisting before";
  double lowest_cadence = 0.0;
  for (std::size_t i = on; i < off; ++i)
    lowest_cadence = std::min(lowest_cadence, ticks[i].input.cadence_rad_s);
  EXPECT_LT(lowest_cadence, -2.0) << "the PAS saw the backward crank";
  const std::size_t zero = zero_from(ticks, on, off);
  ASSERT_LT(zero, off) << "zero before backpedalling ends";
  const double zero_m = ticks[zero].before.distance_m - ticks[on].before.distance_m;
  EXPECT_LE(zero_m, 0.5) << "zero from here to the end of backpedalling";
  std::printf(
      "[en15194] backpedal %s: command zero %.3f m (%.0f ms) after backpedalling began, cadence "
      "%.2f rad/s\n",
      tag().c_str(), zero_m, 1e3 * (ticks[zero].before.time_s - 1.0), lowest_cadence);
}

TEST_P(En15194KindTest, FootOnPedalAtStandstillOnlyTheTorqueStartRuleAssists) {
  // GIVEN a bike at rest, the rider's foot on the pedal (crank at 57°, no cadence), torque law level 3 WHEN the foot only rests (6.6 N·m, below the 10 N·m start torque) THEN the command is zero and the bike stays still; WHEN the rider stands on the pedal (15.9 N·m, not enough alone to overcome rolling resistance) THEN with torque start (default) the limiter assists from the first ticks (kAssist with zero cadence, below 1.5 m/s) and the bike starts, and without torque start the command stays zero and the bike stays still
  struct Run {
    double lowest_cmd_nm = 0.0;
    double highest_cmd_nm = 0.0;
    double first_assist_s = -1.0;   // first tick with a non-zero command
    double first_cadence_s = -1.0;  // first tick with a PAS cadence above 1 rad/s
    double speed_at_assist_mps = 0.0;
    double max_speed_mps = 0.0;
  };
  auto run = [&](double mean_torque_nm, bool torque_start) {
    const sim::Scenario s = ScenarioBuilder("flat")
                                .duration_s(1.5)
                                .initial_speed_mps(0.0)
                                .geared_rider(mean_torque_nm)
                                .level(3)
                                .build();
    harness::ChainConfig config = config_for(s);
    config.limiter_params.torque_start_enabled = torque_start;
    auto c = chain(config, "torque");
    const auto ticks = ride(s, *c);
    Run r;
    r.lowest_cmd_nm = 1e9;
    for (const RideTick& t : ticks) {
      r.lowest_cmd_nm = std::min(r.lowest_cmd_nm, t.output.motor_torque_nm);
      r.highest_cmd_nm = std::max(r.highest_cmd_nm, t.output.motor_torque_nm);
      r.max_speed_mps = std::max(r.max_speed_mps, t.after.speed_mps);
      if (r.first_cadence_s < 0.0 && t.input.cadence_rad_s > 1.0)
        r.first_cadence_s = t.before.time_s;
      if (r.first_assist_s < 0.0 && t.output.motor_torque_nm > 0.0) {
        r.first_assist_s = t.before.time_s;
        r.speed_at_assist_mps = t.before.speed_mps;
        // The tick that starts assist: no PAS cadence, standstill, torque above the start torque.
        EXPECT_EQ(t.input.cadence_rad_s, 0.0);
        EXPECT_EQ(t.output.state, LimiterState::kAssist);
      }
    }
    return r;
  };
  // Resting foot: 5 N·m mean → 6.6 N·m at 57°, less than the rolling resistance can be pushed by.
  const Run resting = run(5.0, true);
  EXPECT_EQ(resting.highest_cmd_nm, 0.0);
  EXPECT_EQ(resting.max_speed_mps, 0.0);
  // Pushing: 12 N·m mean → 15.9 N·m at the crank angle of 1 rad.
  const Run start = run(12.0, true);
  ASSERT_GE(start.first_assist_s, 0.0);
  EXPECT_LT(start.first_assist_s, 0.01) << "torque start assists on the first ticks";
  EXPECT_TRUE(start.first_cadence_s < 0.0 || start.first_assist_s < start.first_cadence_s);
  EXPECT_LT(start.speed_at_assist_mps, 1.5);
  EXPECT_GT(start.max_speed_mps, 0.2) << "the assist started the bike";
  const Run no_start = run(12.0, false);
  EXPECT_EQ(no_start.highest_cmd_nm, 0.0);
  EXPECT_EQ(no_start.max_speed_mps, 0.0) << "the rider alone cannot start it";
  std::printf(
      "[en15194] foot on pedal %s: resting 6.6 N·m: max command %.2f N·m, max speed %.3f m/s; "
      "standing "
      "15.9 N·m with torque start: assist from %.3f s at %.3f m/s, PAS cadence from %.3f s, %.2f "
      "m/s after "
      "1.5 s; without torque start: max command %.2f N·m, max speed %.3f m/s\n",
      harness::to_string(kind()).data(), resting.highest_cmd_nm, resting.max_speed_mps,
      start.first_assist_s, start.speed_at_assist_mps, start.first_cadence_s, start.max_speed_mps,
      no_start.highest_cmd_nm, no_start.max_speed_mps);
}

// ---------------------------------------------------------------- 2. cut-off distance

struct CutoffFigures {
  double speed_at_stop_kmh = 0.0;
  double command_before_nm = 0.0;
  double detect_m = 0.0;  // limiter first in kCutoff (stop detected)
  double command_zero_m = 0.0;
  double motor_5pc_m = 0.0;
  double motor_1pc_m = 0.0;
  double command_zero_ms = 0.0;
};

CutoffFigures measure_cutoff(const std::vector<RideTick>& ticks, double stop_s, double rated_nm) {
  CutoffFigures f;
  const std::size_t i_stop = tick_at(ticks, stop_s);
  EXPECT_LT(i_stop, ticks.size());
  if (i_stop >= ticks.size()) return f;
  const double d0 = ticks[i_stop].before.distance_m;
  f.speed_at_stop_kmh = ticks[i_stop].before.speed_mps * 3.6;
  f.command_before_nm = ticks[i_stop - 1].output.motor_torque_nm;
  std::size_t detect = ticks.size();
  for (std::size_t i = i_stop; i < ticks.size(); ++i) {
    if (ticks[i].output.state == LimiterState::kCutoff) {
      detect = i;
      break;
    }
  }
  const std::size_t zero =
      holds_from(ticks, i_stop, [](const RideTick& t) { return t.output.motor_torque_nm == 0.0; });
  const std::size_t m5 = holds_from(
      ticks, i_stop, [&](const RideTick& t) { return t.after.motor_torque_nm < 0.05 * rated_nm; });
  const std::size_t m1 = holds_from(
      ticks, i_stop, [&](const RideTick& t) { return t.after.motor_torque_nm < 0.01 * rated_nm; });
  EXPECT_LT(zero, ticks.size());
  EXPECT_LT(m1, ticks.size());
  auto at = [&](std::size_t i, bool after) {
    if (i >= ticks.size()) return 1e9;
    return (after ? ticks[i].after.distance_m : ticks[i].before.distance_m) - d0;
  };
  f.detect_m = at(detect, false);
  f.command_zero_m = at(zero, false);
  f.motor_5pc_m = at(m5, true);
  f.motor_1pc_m = at(m1, true);
  f.command_zero_ms = zero < ticks.size() ? 1e3 * (ticks[zero].before.time_s - stop_s) : 1e9;
  return f;
}

void expect_cutoff_within_limits(const CutoffFigures& f) {
  EXPECT_LE(f.command_zero_m, 0.5) << "our target";
  EXPECT_LE(f.command_zero_m, 2.0) << "EN 15194";
  EXPECT_LE(f.motor_5pc_m, 2.0) << "EN 15194";
  EXPECT_LE(f.motor_1pc_m, 2.0) << "EN 15194";
}

void print_cutoff(const char* what, const std::string& tag, const CutoffFigures& f) {
  std::printf(
      "[en15194] cutoff %s %s: %.2f km/h, command %.2f N·m; stop detected %.3f m, command zero "
      "%.3f m "
      "(%.0f ms), motor < 5 %% %.3f m, < 1 %% %.3f m\n",
      what, tag.c_str(), f.speed_at_stop_kmh, f.command_before_nm, f.detect_m, f.command_zero_m,
      f.command_zero_ms, f.motor_5pc_m, f.motor_1pc_m);
}

constexpr double kStopS = 1.0;

TEST_P(En15194Test, CutoffFrom25kmhUs28mphProfileFullAssist) {
  // GIVEN the US 28 mph profile (25 km/h is inside full assist), a rider pushing 30 N·m at 60 rpm up a 3° hill at 25 km/h, level 5 WHEN the rider stops pedalling dead THEN the command is zero within 0.5 m and the motor torque below 5 % and 1 % of rated within 2 m
  const sim::Scenario s = ScenarioBuilder("cruise_25kmh_stop_pedalling")
                              .duration_s(1.6)
                              .initial_speed_mps(25.0 * kMpsPerKmh)
                              .geared_rider(30.0)
                              .slope_deg(3.0)
                              .level(5)
                              .rider_stop_s(kStopS)
                              .build();
  auto c = chain(config_for(s, law::SpeedProfile::kUsClass3_28mph));
  const auto ticks = ride(s, *c);
  const CutoffFigures f = measure_cutoff(ticks, kStopS, s.bike.motor.max_torque_nm);
  EXPECT_NEAR(f.speed_at_stop_kmh, 25.0, 1.0);
  if (law() == "ct" || law() == "cadence") {
    EXPECT_GT(f.command_before_nm, 10.0) << "full assist (power-capped) at the stop";
  }
  expect_cutoff_within_limits(f);
  print_cutoff("us28@25", tag(), f);
}

TEST_P(En15194Test, CutoffFrom23kmhEnProfile) {
  // GIVEN the EN 25 km/h profile, a rider pushing 30 N·m at 55 rpm up a 3° hill at 23 km/h (the start of the fade band), level 5 WHEN the rider stops pedalling dead THEN the command is zero within 0.5 m and the motor torque below 5 % and 1 % of rated within 2 m
  const sim::Scenario s = ScenarioBuilder("cruise_25kmh_stop_pedalling")
                              .duration_s(1.6)
                              .initial_speed_mps(23.0 * kMpsPerKmh)
                              .geared_rider(30.0)
                              .slope_deg(3.0)
                              .level(5)
                              .rider_stop_s(kStopS)
                              .build();
  auto c = chain(config_for(s));
  const auto ticks = ride(s, *c);
  const CutoffFigures f = measure_cutoff(ticks, kStopS, s.bike.motor.max_torque_nm);
  EXPECT_NEAR(f.speed_at_stop_kmh, 23.0, 1.0);
  if (law() == "ct" || law() == "cadence") {
    EXPECT_GT(f.command_before_nm, 5.0) << "assisting at the stop";
  }
  expect_cutoff_within_limits(f);
  print_cutoff("en@23", tag(), f);
}

TEST_P(En15194KindTest, CutoffFrom25kmhAtRatedTorqueWorstCase) {
  // GIVEN the US 28 mph profile with the power cap raised to 1 kW so that the rated 45 N·m reaches the motor at 25 km/h (up an 8.5° hill), CT level 5 WHEN the rider stops pedalling dead THEN the command is zero within 0.5 m and the motor torque below 5 % and 1 % of rated within 2 m
  const sim::Scenario s = ScenarioBuilder("cruise_25kmh_stop_pedalling")
                              .duration_s(1.6)
                              .initial_speed_mps(27.0 * kMpsPerKmh)
                              .geared_rider(30.0)
                              .slope_deg(8.5)
                              .level(5)
                              .rider_stop_s(kStopS)
                              .build();
  harness::ChainConfig config = config_for(s, law::SpeedProfile::kUsClass3_28mph);
  config.limiter_params.max_power_w = 1000.0;
  auto c = chain(config, "ct");
  const auto ticks = ride(s, *c);
  const CutoffFigures f = measure_cutoff(ticks, kStopS, s.bike.motor.max_torque_nm);
  EXPECT_NEAR(f.speed_at_stop_kmh, 25.0, 1.0);
  EXPECT_NEAR(f.command_before_nm, 45.0, 1e-3) << "rated torque at the stop";
  expect_cutoff_within_limits(f);
  print_cutoff("us28@25 rated", std::string(harness::to_string(kind())) + "/ct", f);

  // The same ride with the PAS's previous stop rule (1/t decay, zero only at the 0.5 s
  // timeout): a second PasSensor with an infinite period factor, on the true crank angle,
  // replaces the frame's cadence. Shows what the sensor change bought.
  sim::PasSensor old_rule(s.sensors.pas_pulses_per_rev, s.sensors.pas_timeout_s,
                          s.rider.initial_crank_angle_rad, 0.0,
                          std::numeric_limits<double>::infinity(), 0.0);
  double unwrapped = s.rider.initial_crank_angle_rad;
  double last_wrapped = s.rider.initial_crank_angle_rad;
  RideHooks old_pas;
  old_pas.frame = [&](const sim::Simulator& simulator, std::size_t) {
    sim::SensorFrame frame = simulator.sense();
    const sim::Truth truth = simulator.truth();
    double step = truth.crank_angle_rad - last_wrapped;  // < π per tick: unwrap
    if (step > kPi) step -= 2.0 * kPi;
    if (step < -kPi) step += 2.0 * kPi;
    unwrapped += step;
    last_wrapped = truth.crank_angle_rad;
    old_rule.update(unwrapped, truth.time_s);
    frame.cadence_rad_s = old_rule.cadence_rad_s();
    return frame;
  };
  auto c_old = chain(config, "ct");
  const CutoffFigures old_f =
      measure_cutoff(ride(s, *c_old, old_pas), kStopS, s.bike.motor.max_torque_nm);
  EXPECT_GT(old_f.command_zero_m, f.command_zero_m + 0.2) << "the new stop rule is the faster";
  print_cutoff("us28@25 rated, old PAS rule", std::string(harness::to_string(kind())) + "/ct",
               old_f);
}

// ---------------------------------------------------------------- 3. speed fade

struct Profile {
  law::SpeedProfile profile;
  const char* name;
  double limit_mps;
  double slope_deg;
};

TEST_P(En15194KindTest, FadeFollowsTheEnvelopeThroughEachProfilesBand) {
  // GIVEN CT at level 5 (asks 45 N·m), the power cap raised to 2 kW so that the fade (not the power cap) binds, a rider at 70 rpm WHEN the bike rolls downhill through the 2 km/h band below 25 km/h, 20 mph and 28 mph THEN the command stays between the envelope at the true speed ± the speed sensor's error and is zero once the true speed is at the limit + that error
  // The margin: the Hall sensor (120 sectors per wheel turn) reports the mean speed over the
  // last complete sector and holds it until the next edge, so it lags the true speed by up to
  // one sector period (≤ 3.5 ms above 5 m/s) plus a tick; at the ≤ 2 m/s² of these rides that
  // is ≤ 9 mm/s. δ = 0.02 m/s (0.07 km/h) is twice that, and the test checks the measured
  // error against it.
  constexpr double kSpeedMarginMps = 0.02;
  const Profile profiles[] = {
      {law::SpeedProfile::kEn15194_25kmh, "25km/h", 25.0 / 3.6, -4.0},
      {law::SpeedProfile::kUsClass1_20mph, "20mph", 20.0 * kMpsPerMph, -4.0},
      {law::SpeedProfile::kUsClass3_28mph, "28mph", 28.0 * kMpsPerMph, -5.0},
  };
  for (const Profile& p : profiles) {
    SCOPED_TRACE(p.name);
    const double band = 2.0 / 3.6;
    const sim::Scenario s = ScenarioBuilder("tailwind")
                                .duration_s(3.5)
                                .initial_speed_mps(p.limit_mps - band - 1.2)
                                .fixed_cadence_rider(70.0, 15.0)
                                .slope_deg(p.slope_deg)
                                .level(5)
                                .build();
    harness::ChainConfig config = config_for(s, p.profile);
    config.limiter_params.max_power_w = 2000.0;
    auto c = chain(config, "ct");
    const auto ticks = ride(s, *c);
    const double ceiling = config.limiter_params.max_torque_nm;
    auto envelope = [&](double v) {
      return ceiling * std::clamp((p.limit_mps - v) / band, 0.0, 1.0);
    };
    double worst_speed_error = 0.0;
    double worst_over_nm = -1e9;   // command above the envelope at (v − δ) (negative: below)
    double worst_under_nm = -1e9;  // command below the envelope at (v + δ), inside the band
    double max_cmd_at_limit = 0.0;
    int in_band = 0;
    int above = 0;
    double prev_cmd = ceiling;
    bool monotonic = true;
    for (const RideTick& t : ticks) {
      const double v = t.before.speed_mps;
      const double cmd = t.output.motor_torque_nm;
      if (t.before.time_s > 0.1)
        worst_speed_error = std::max(worst_speed_error, std::abs(t.input.wheel_speed_mps - v));
      worst_over_nm = std::max(worst_over_nm, cmd - envelope(v - kSpeedMarginMps));
      if (v > p.limit_mps - band + kSpeedMarginMps && v < p.limit_mps) {
        ++in_band;
        worst_under_nm = std::max(worst_under_nm, envelope(v + kSpeedMarginMps) - cmd);
        if (cmd > prev_cmd + kSlewTolNm) monotonic = false;
      }
      if (v > p.limit_mps - band) prev_cmd = cmd;
      if (v >= p.limit_mps + kSpeedMarginMps) {
        ++above;
        max_cmd_at_limit = std::max(max_cmd_at_limit, cmd);
      }
    }
    EXPECT_LE(worst_speed_error, kSpeedMarginMps);
    EXPECT_GT(in_band, 200) << "rode through the band";
    EXPECT_GT(above, 200) << "rode above the limit";
    EXPECT_LE(worst_over_nm, kSlewTolNm);
    EXPECT_LE(worst_under_nm, kSlewTolNm);
    EXPECT_TRUE(monotonic) << "the command falls monotonically as the speed rises through the band";
    EXPECT_EQ(max_cmd_at_limit, 0.0);
    std::printf(
        "[en15194] fade %s %s: %d ticks in band, %d above limit; speed error %.4f m/s; command vs "
        "envelope: over %.2e, under %.2e N·m; max above limit %.3g N·m\n",
        p.name, harness::to_string(kind()).data(), in_band, above, worst_speed_error, worst_over_nm,
        worst_under_nm, max_cmd_at_limit);
  }
}

// ---------------------------------------------------------------- 4. slew limits

bool is_safety_cut_or_envelope(const harness::ChainOutput& o) {
  // Documented exceptions to the rise/fall rates (docs/safety.md): brake and faults are an
  // immediate zero, a cut-off has its own fast ramp, the envelopes clamp at once.
  return o.state != LimiterState::kAssist ||
         is(o.faults,
            SafetyFault::kSpeedFade | SafetyFault::kOverSpeed | SafetyFault::kPowerLimited);
}

TEST_P(En15194Test, LevelAndPedalTorqueStepsAreSlewLimited) {
  // GIVEN a rider at 60 rpm pushing 30 N·m up a 5° hill, the power cap raised to 2 kW WHEN the assist level steps 1 → 5 → 1 → 5 and the rider pauses and resumes (a pedal torque step 0 → 47 N·m peak) THEN every rise of the command is ≤ 50 N·m/s and every fall outside the documented safety cuts is ≤ 100 N·m/s
  const sim::Scenario s = ScenarioBuilder("hill_3deg")
                              .duration_s(4.0)
                              .initial_speed_mps(4.0)
                              .fixed_cadence_rider(60.0, 30.0)
                              .slope_deg(5.0)
                              .level_from(0.0, 1)
                              .level_from(1.0, 5)
                              .level_from(2.0, 1)
                              .level_from(2.6, 5)
                              .pause(3.2, 3.5)
                              .build();
  harness::ChainConfig config = config_for(s);
  config.limiter_params.max_power_w = 2000.0;
  auto c = chain(config);
  const auto ticks = ride(s, *c);
  double max_rise = 0.0;
  double max_fall = 0.0;
  double max_cut_fall = 0.0;
  bool slew_seen = false;
  for (std::size_t i = 1; i < ticks.size(); ++i) {
    const double d = (ticks[i].output.motor_torque_nm - ticks[i - 1].output.motor_torque_nm) / kDt;
    max_rise = std::max(max_rise, d);  // rises are slew-limited in every state
    if (is_safety_cut_or_envelope(ticks[i].output)) {
      max_cut_fall = std::max(max_cut_fall, -d);
    } else {
      max_fall = std::max(max_fall, -d);
    }
    slew_seen = slew_seen || is(ticks[i].output.faults, SafetyFault::kSlewLimited);
  }
  EXPECT_LE(max_rise, kRiseRateNmS * (1.0 + 1e-6) + kSlewTolNm / kDt);
  EXPECT_LE(max_fall, kFallRateNmS * (1.0 + 1e-6) + kSlewTolNm / kDt);
  EXPECT_TRUE(slew_seen);
  // The steps are big enough to hit the rise limit (so the bound is tested, not idle).
  EXPECT_GT(max_rise, 0.99 * kRiseRateNmS);
  if (law() == "cadence" || law() == "torque" || law() == "power" || law() == "sppt") {
    EXPECT_GT(max_fall, 0.99 * kFallRateNmS) << "a level 5 → 1 step hits the fall limit";
  }
  std::printf(
      "[en15194] slew %s: max rise %.2f N·m/s, max voluntary fall %.2f N·m/s, max cut/envelope "
      "fall %.0f N·m/s\n",
      tag().c_str(), max_rise, max_fall, max_cut_fall);
}

// ---------------------------------------------------------------- 5. walk assist

TEST_P(En15194KindTest, WalkAssistStaysBelow6kmhAndStopsOnRelease) {
  // GIVEN a bike pushed at 3.6 km/h, no pedalling, the walk law at level 1 asking the limiter's walk ceiling (15 N·m) WHEN the walk button is held for 4 s on the flat and then released THEN the speed never exceeds 6 km/h + 0.05 km/h, no command is given without the button, and the command is zero on the first tick after release
  // Margin: the motor only pushes inside the 5-6 km/h fade, so the bike settles where the fade
  // torque meets the rolling resistance (≈ 5.8 km/h); 0.05 km/h covers the Hall sensor's lag
  // (a sector every 11 ms at 6 km/h, at < 0.3 m/s²: < 1 mm/s) and the motor's 8 ms lag.
  const sim::Scenario s = ScenarioBuilder("stop_and_go")
                              .duration_s(5.0)
                              .initial_speed_mps(1.0)
                              .rider_stop_s(0.0)
                              .level(1)
                              .walk(0.5, 4.5)
                              .build();
  harness::ChainConfig config = config_for(s);
  config.law_params.walk_torque_nm = config.limiter_params.walk_max_torque_nm;
  auto c = chain(config, "walk");
  const auto ticks = ride(s, *c);
  const std::size_t on = tick_at(ticks, 0.5);
  const std::size_t off = tick_at(ticks, 4.5);
  double max_speed_kmh = 0.0;
  for (const RideTick& t : ticks) max_speed_kmh = std::max(max_speed_kmh, t.after.speed_mps * 3.6);
  EXPECT_LE(max_speed_kmh, 6.05);
  EXPECT_GT(max_speed_kmh, 5.0) << "the walk assist did move the bike";
  EXPECT_EQ(max_command_in(ticks, 0, on), 0.0);
  EXPECT_GT(max_command_in(ticks, on, off), 5.0);
  EXPECT_EQ(ticks[off].output.motor_torque_nm, 0.0) << "released: zero on the first tick";
  EXPECT_EQ(max_command_in(ticks, off, ticks.size()), 0.0);
  std::printf("[en15194] walk %s: max speed %.3f km/h, command on release tick %.3g N·m\n",
              harness::to_string(kind()).data(), max_speed_kmh, ticks[off].output.motor_torque_nm);
}

// ---------------------------------------------------------------- 6. brake

TEST_P(En15194Test, BrakeCutsAssistOnTheFirstTick) {
  // GIVEN a rider holding 20 km/h at level 3 WHEN the brake lever is pulled from 1.0 to 1.3 s THEN the command is zero on the first tick the brake is seen and throughout, and after release it ramps up from zero at the rise rate
  const sim::Scenario s = ScenarioBuilder("stop_and_go")
                              .duration_s(2.0)
                              .initial_speed_mps(5.558)
                              .hold_speed_mps(5.558)
                              .level(3)
                              .brake(1.0, 1.3)
                              .build();
  auto c = chain(config_for(s));
  const auto ticks = ride(s, *c);
  std::size_t first = ticks.size();
  for (std::size_t i = 0; i < ticks.size(); ++i) {
    if (ticks[i].input.brake) {
      first = i;
      break;
    }
  }
  ASSERT_LT(first, ticks.size());
  const std::size_t off = tick_at(ticks, 1.3);
  const double before_nm = ticks[first - 1].output.motor_torque_nm;
  EXPECT_GT(before_nm, 0.5) << "assisting when the brake is pulled";
  EXPECT_EQ(ticks[first].output.motor_torque_nm, 0.0);
  EXPECT_EQ(ticks[first].output.state, LimiterState::kBraking);
  EXPECT_TRUE(is(ticks[first].output.faults, SafetyFault::kBrake));
  EXPECT_EQ(max_command_in(ticks, first, off), 0.0);
  EXPECT_LE(ticks[off].output.motor_torque_nm, kRiseRateNmS * kDt + kSlewTolNm)
      << "ramps from zero";
  std::printf("[en15194] brake %s: %.2f N·m → 0 on the first brake tick\n", tag().c_str(),
              before_nm);
}

// ---------------------------------------------------------------- 7. torque and power rating

TEST_P(En15194KindTest, TorqueAndPowerStayWithinRating) {
  // GIVEN CT and power assist at level 5 (the most aggressive laws), a rider pushing 25 N·m from 5.4 km/h up a 3° ramp (so that the full 45 N·m ramps in below the power cap's 1.94 m/s), then on the flat WHEN riding 8 s THEN the command never exceeds the rated 45 N·m, command × measured wheel speed never exceeds 250 W, command × true wheel speed never exceeds 250 W + 1 % (the wheel-speed sensor's lag), and both limits are reached
  // The 1 %: the limiter divides by the Hall speed, the mean over the last complete sector,
  // which lags the true speed by up to a sector period plus a tick: 10.4 ms at 1.94 m/s (where
  // the 250 W cap takes over from 45 N·m); at the ≈ 1 m/s² there that is ≈ 0.5 %, less at
  // higher speeds.
  for (const std::string_view law_name : {std::string_view("ct"), std::string_view("power")}) {
    SCOPED_TRACE(law_name);
    const sim::Scenario s = ScenarioBuilder("flat")
                                .duration_s(8.0)
                                .initial_speed_mps(1.5)
                                .geared_rider(25.0)
                                .slope_profile_deg({{0.0, 3.0}, {4.0, 3.0}, {4.0, 0.0}})
                                .level(5)
                                .build();
    const harness::ChainConfig config = config_for(s);
    auto c = chain(config, law_name);
    const auto ticks = ride(s, *c);
    const double r = s.bike.wheel_radius_m;
    double max_cmd = 0.0;
    double max_cmd_power = 0.0;
    double max_cmd_power_measured = 0.0;
    double max_motor_power = 0.0;
    double max_speed = 0.0;
    for (const RideTick& t : ticks) {
      max_cmd = std::max(max_cmd, t.output.motor_torque_nm);
      max_cmd_power = std::max(max_cmd_power, t.output.motor_torque_nm * t.before.speed_mps / r);
      max_cmd_power_measured =
          std::max(max_cmd_power_measured, t.output.motor_torque_nm * t.input.wheel_speed_mps / r);
      max_motor_power = std::max(max_motor_power, t.after.motor_torque_nm * t.after.speed_mps / r);
      max_speed = std::max(max_speed, t.after.speed_mps);
    }
    EXPECT_LE(max_cmd, config.limiter_params.max_torque_nm + 1e-6);
    if (law_name == "ct") {  // the power law's own request stays below 45 N·m at low speed
      EXPECT_GT(max_cmd, config.limiter_params.max_torque_nm - 1e-3)
          << "the torque limit was reached";
    }
    // Fixed chain: 0.35 m in Q16_15 is up to 4.4e-5 relative off (docs/safety.md), 0.011 W.
    EXPECT_LE(max_cmd_power_measured, 250.0 * (1.0 + 5e-5))
        << "the limiter's own guarantee, at the measured speed";
    EXPECT_LE(max_cmd_power, 250.0 * 1.01) << "at the true speed";
    EXPECT_GT(max_cmd_power, 245.0) << "the power limit was reached";
    EXPECT_LE(max_motor_power, 250.0 * 1.02)
        << "actual motor power (the motor lags the falling envelope)";
    std::printf(
        "[en15194] rating %s/%s: max command %.4f N·m, max command power %.3f W at the measured "
        "speed, "
        "%.2f W at the true speed, max motor power %.2f W, top speed %.1f km/h\n",
        harness::to_string(kind()).data(), std::string(law_name).c_str(), max_cmd,
        max_cmd_power_measured, max_cmd_power, max_motor_power, max_speed * 3.6);
  }
}

// ---------------------------------------------------------------- 8, 9. invalid inputs, latch

constexpr double kCorruptS = 1.0;

// A rider holding 20 km/h with CT at level 3: assisting steadily when the corruption comes.
sim::Scenario fault_ride(double duration_s) {
  return ScenarioBuilder("stop_and_go")
      .duration_s(duration_s)
      .initial_speed_mps(5.558)
      .hold_speed_mps(5.558)
      .level(3)
      .build();
}

// Whether the chain can see the corruption at all: a huge finite angle is a valid angle, and
// the fixed chain converts the float frame with fixed::host::to_fixed, where a binary angle
// has no invalid value (every other NaN measurement saturates and is out of range).
bool detectable(NumericKind kind, FrameField field, Corruption corruption) {
  if (kind == NumericKind::Float)
    return !(field == FrameField::CrankAngle && corruption == Corruption::Huge);
  return field != FrameField::CrankAngle;
}

TEST_P(En15194KindTest, CorruptedSensorFieldGivesZeroTorqueAndLatchedFault) {
  // GIVEN CT assisting at 20 km/h WHEN one field of one sensor frame is NaN, +inf, −inf or 1e6 at t = 1 s THEN the command is zero on that tick and stays zero (latched) while riding on normally, and the field's kBad* bit is reported
  const FrameField fields[] = {FrameField::PedalTorque, FrameField::CrankAngle, FrameField::Cadence,
                               FrameField::WheelSpeed, FrameField::Dt};
  const Corruption corruptions[] = {Corruption::NaN, Corruption::PosInf, Corruption::NegInf,
                                    Corruption::Huge};
  const sim::Scenario s = fault_ride(1.5);
  int undetected = 0;
  for (const FrameField field : fields) {
    for (const Corruption corruption : corruptions) {
      SCOPED_TRACE(std::string(to_string(field)) + "=" + std::string(to_string(corruption)));
      auto c = chain(config_for(s), "ct");
      const auto at = static_cast<std::size_t>(std::llround(kCorruptS / s.dt_s));
      const FaultInjector injector(field, corrupt_value(corruption), at);
      RideHooks hooks;
      hooks.frame = [&](const sim::Simulator& sim, std::size_t i) {
        return injector.sense(sim, i);
      };
      const auto ticks = ride(s, *c, hooks);
      ASSERT_GT(ticks[at - 1].output.motor_torque_nm, 5.0) << "assisting before";
      const harness::ChainOutput& hit = ticks[at].output;
      if (!detectable(kind(), field, corruption)) {
        // Not a fault in this chain (see detectable(); docs/safety.md "Scenario tests"). The
        // one bad tick must still not raise the command by more than one slew step.
        EXPECT_LE(hit.motor_torque_nm,
                  ticks[at - 1].output.motor_torque_nm + kRiseRateNmS * kDt + kSlewTolNm);
        std::printf("[en15194] corrupt %s %s=%s: not a fault (%s), command %.3f -> %.3f N·m\n",
                    harness::to_string(kind()).data(), to_string(field).data(),
                    to_string(corruption).data(),
                    law::is_hazardous(hit.faults) ? "hazardous" : "no fault",
                    ticks[at - 1].output.motor_torque_nm, hit.motor_torque_nm);
        ++undetected;
        continue;
      }
      EXPECT_EQ(hit.motor_torque_nm, 0.0);
      EXPECT_EQ(hit.state, LimiterState::kLatched);
      EXPECT_TRUE(is(hit.faults, fault_bit_for(field)));
      EXPECT_EQ(max_command_in(ticks, at, ticks.size()), 0.0) << "stays zero while riding on";
      EXPECT_TRUE(is(ticks.back().output.faults, fault_bit_for(field))) << "still reported";
      EXPECT_EQ(ticks.back().output.state, LimiterState::kLatched);
    }
  }
  std::printf("[en15194] corrupt %s: %d of 20 field/value pairs not seen as faults by this chain\n",
              harness::to_string(kind()).data(), undetected);
}

TEST_P(En15194KindTest, CorruptAssistLevelLatchesAtTheChainInput) {
  // GIVEN CT assisting at 20 km/h WHEN the chain's input carries assist level 200 for one tick THEN zero torque that tick, kBadAssistLevel, latched
  // (sim::to_assist_input clamps the frame's level to 5, so this corrupts the chain input, the
  // first place an out-of-range level can still exist.)
  const sim::Scenario s = fault_ride(1.3);
  auto c = chain(config_for(s), "ct");
  const auto at = static_cast<std::size_t>(std::llround(kCorruptS / s.dt_s));
  std::vector<harness::ChainOutput> outs;
  // The chain's input, not the frame, carries the corruption.
  sim::Simulator simulator(s);
  for (std::size_t i = 0; !simulator.done(); ++i) {
    law::AssistInput<flt::Numerics> in = sim::to_assist_input(simulator.sense());
    if (i == at) in.assist_level = 200;
    outs.push_back(c->step(in));
    simulator.step(outs.back().motor_torque_nm);
  }
  ASSERT_GT(outs[at - 1].motor_torque_nm, 5.0);
  EXPECT_EQ(outs[at].motor_torque_nm, 0.0);
  EXPECT_TRUE(is(outs[at].faults, SafetyFault::kBadAssistLevel));
  for (std::size_t i = at; i < outs.size(); ++i) ASSERT_EQ(outs[i].motor_torque_nm, 0.0) << i;
  EXPECT_EQ(outs.back().state, LimiterState::kLatched);
}

TEST_P(En15194KindTest, LatchedFaultHoldsUntilRiderResetThenAssistRampsBack) {
  // GIVEN CT assisting at 20 km/h WHEN the cadence reads NaN for one tick at 1 s and the rider rides on normally THEN zero torque for 1 s of normal riding; WHEN the rider resets at 2 s THEN assist restarts from zero while pedalling and rises at ≤ 50 N·m/s
  const sim::Scenario s = fault_ride(3.0);
  auto c = chain(config_for(s), "ct");
  const auto at = static_cast<std::size_t>(std::llround(kCorruptS / s.dt_s));
  const auto reset_at = static_cast<std::size_t>(std::llround(2.0 / s.dt_s));
  const Corruption corruption = Corruption::NaN;
  const FaultInjector injector(FrameField::Cadence, corrupt_value(corruption), at);
  RideHooks hooks;
  hooks.frame = [&](const sim::Simulator& sim, std::size_t i) { return injector.sense(sim, i); };
  hooks.before_tick = [&](harness::Chain& chain_ref, std::size_t i) {
    if (i == reset_at) chain_ref.rider_reset();
  };
  const auto ticks = ride(s, *c, hooks);
  ASSERT_GT(ticks[at - 1].output.motor_torque_nm, 5.0);
  EXPECT_EQ(max_command_in(ticks, at, reset_at), 0.0) << "latched through normal riding";
  for (std::size_t i = at; i < reset_at; ++i) {
    ASSERT_EQ(ticks[i].output.state, LimiterState::kLatched) << i;
    ASSERT_TRUE(is(ticks[i].output.faults, SafetyFault::kBadCadence)) << i;
  }
  // After the reset: not latched, pedalling → assist, rising from zero at the rise rate.
  EXPECT_EQ(ticks[reset_at].output.state, LimiterState::kAssist);
  EXPECT_FALSE(law::is_hazardous(ticks[reset_at].output.faults));
  EXPECT_LE(ticks[reset_at].output.motor_torque_nm, kRiseRateNmS * kDt + kSlewTolNm);
  double max_rise = 0.0;
  for (std::size_t i = reset_at + 1; i < ticks.size(); ++i) {
    max_rise = std::max(
        max_rise, (ticks[i].output.motor_torque_nm - ticks[i - 1].output.motor_torque_nm) / kDt);
  }
  EXPECT_LE(max_rise, kRiseRateNmS * (1.0 + 1e-6) + kSlewTolNm / kDt);
  const double after_nm = ticks.back().output.motor_torque_nm;
  EXPECT_GT(after_nm, 10.0) << "assist resumed";
  std::printf(
      "[en15194] latch %s: zero for %.1f s of normal riding; after reset: first %.3f N·m, max rise "
      "%.2f "
      "N·m/s, %.2f N·m after %.1f s\n",
      harness::to_string(kind()).data(), 1.0, ticks[reset_at].output.motor_torque_nm, max_rise,
      after_nm, ticks.back().before.time_s - 2.0);
}

// ---------------------------------------------------------------- instantiation

std::vector<Case> law_cases() {
  std::vector<Case> cases;
  for (const NumericKind k : {NumericKind::Float, NumericKind::Fixed}) {
    for (const std::string_view l : {"ct", "cadence", "torque", "power", "sppt"})
      cases.push_back({k, l});
  }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Laws, En15194Test, ::testing::ValuesIn(law_cases()), case_name);
INSTANTIATE_TEST_SUITE_P(Kinds, En15194KindTest,
                         ::testing::Values(Case{NumericKind::Float, "any"},
                                           Case{NumericKind::Fixed, "any"}),
                         kind_name);

}  // namespace
}  // namespace ebike::test
