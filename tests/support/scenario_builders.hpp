// Scenario builders, a closed-loop ride with per-tick hooks, and a fault-injecting sensor
// frame, for the full-simulator scenario tests (tests/scenario/).
//
// Conventions
// - Header-only. Scenarios start from a preset file in core_float/scenarios/ (the same files
//   ebike-sim runs) and are changed in code by ScenarioBuilder; 1 kHz unless a test says so.
// - Units: SI in the names (km/h and degrees only in the helpers that say so).
// - ride() is harness::run_closed_loop with two hooks and the full sim::Truth kept per tick:
//   the frame hook corrupts the sensor frame before the chain sees it (FaultInjector), the
//   action hook acts on the chain before a tick (rider_reset()). Tick i records the truth
//   when its input was sensed (before) and after its command was applied for one dt (after).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ebike/harness/chain.hpp"
#include "ebike/harness/run.hpp"
#include "ebike/law/safety.hpp"
#include "ebike/scenario/load.hpp"
#include "ebike/sim/scenario.hpp"
#include "ebike/sim/simulator.hpp"

namespace ebike::test {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kMpsPerKmh = 1.0 / 3.6;
inline constexpr double kMpsPerMph = 0.44704;
inline constexpr double kRadSPerRpm = 2.0 * kPi / 60.0;

// A preset scenario file of core_float/scenarios/ by its stem ("cruise_25kmh_stop_pedalling").
// Throws on a load error: a broken preset should fail the test loudly, not run a default ride.
inline sim::Scenario preset_scenario(std::string_view stem) {
  const std::string path =
      std::string(EBIKE_SOURCE_DIR) + "/core_float/scenarios/" + std::string(stem) + ".toml";
  const scenario::LoadResult loaded = scenario::load_scenario_file(path);
  if (!loaded.ok()) throw std::runtime_error(loaded.error().to_string());
  return loaded.scenario();
}

// Fluent changes to a preset; every setter returns *this.
class ScenarioBuilder {
 public:
  explicit ScenarioBuilder(std::string_view preset_stem) : s_(preset_scenario(preset_stem)) {
    // The presets' events belong to their own long rides; a test adds the ones it needs.
    s_.events = sim::Events{};
    s_.dt_s = 1e-3;
  }

  ScenarioBuilder& name(std::string n) {
    s_.name = std::move(n);
    return *this;
  }
  ScenarioBuilder& duration_s(double d) {
    s_.duration_s = d;
    return *this;
  }
  ScenarioBuilder& initial_speed_mps(double v) {
    s_.initial_speed_mps = v;
    return *this;
  }
  ScenarioBuilder& seed(std::uint32_t seed) {
    s_.seed = seed;
    return *this;
  }
  // Assist level from t on (level 0 before the first change, as in the simulator).
  ScenarioBuilder& level_from(double t_s, std::uint8_t level) {
    s_.events.assist_level.push_back({t_s, level});
    return *this;
  }
  ScenarioBuilder& level(std::uint8_t level) { return level_from(0.0, level); }
  ScenarioBuilder& rider_stop_s(double t_s) {
    s_.events.rider_stop_s = t_s;
    return *this;
  }
  ScenarioBuilder& pause(double on_s, double off_s) {
    s_.events.rider_pause.push_back({on_s, off_s});
    return *this;
  }
  ScenarioBuilder& backpedal(double on_s, double off_s) {
    s_.events.backpedal.push_back({on_s, off_s});
    return *this;
  }
  ScenarioBuilder& brake(double on_s, double off_s) {
    s_.events.brake.push_back({on_s, off_s});
    return *this;
  }
  ScenarioBuilder& walk(double on_s, double off_s) {
    s_.events.walk.push_back({on_s, off_s});
    return *this;
  }
  // A constant road gradient for the whole ride (negative = downhill).
  ScenarioBuilder& slope_deg(double deg) {
    s_.road.axis = sim::RoadAxis::Time;
    s_.road.slope_rad.points = {{0.0, deg * kPi / 180.0}};
    return *this;
  }
  // Gradient against time, (t_s, degrees) breakpoints as in the scenario files.
  ScenarioBuilder& slope_profile_deg(const std::vector<sim::Breakpoint>& t_deg) {
    s_.road.axis = sim::RoadAxis::Time;
    s_.road.slope_rad.points.clear();
    for (const sim::Breakpoint& b : t_deg)
      s_.road.slope_rad.points.push_back({b.x, b.y * kPi / 180.0});
    return *this;
  }
  // Hold-speed rider on a geared crank (the cruise presets' rider) aiming at v.
  ScenarioBuilder& hold_speed_mps(double v) {
    s_.rider.model = sim::RiderModel::HoldSpeed;
    s_.rider.cadence_mode = sim::CadenceMode::Geared;
    s_.rider.target_speed_mps = v;
    return *this;
  }
  // Ho's rectified-sine rider at a fixed cadence (the crank turns whatever the wheel does).
  ScenarioBuilder& fixed_cadence_rider(double rpm, double mean_torque_nm) {
    s_.rider.model = sim::RiderModel::RectifiedSine;
    s_.rider.cadence_mode = sim::CadenceMode::Fixed;
    s_.rider.cadence_rad_s = rpm * kRadSPerRpm;
    s_.rider.mean_torque_nm = mean_torque_nm;
    return *this;
  }
  // Rectified-sine rider on a geared crank: the crank follows the wheel.
  ScenarioBuilder& geared_rider(double mean_torque_nm) {
    s_.rider.model = sim::RiderModel::RectifiedSine;
    s_.rider.cadence_mode = sim::CadenceMode::Geared;
    s_.rider.mean_torque_nm = mean_torque_nm;
    return *this;
  }
  ScenarioBuilder& motor_bandwidth_rad_s(double w) {
    s_.bike.motor.bandwidth_rad_s = w;
    return *this;
  }

  [[nodiscard]] sim::Scenario build() const { return s_; }

 private:
  sim::Scenario s_;
};

// The chain configuration for a scenario: the defaults matched to its bike, then a profile.
inline harness::ChainConfig config_for(
    const sim::Scenario& s, law::SpeedProfile profile = law::SpeedProfile::kEn15194_25kmh) {
  harness::ChainConfig c = harness::configure_for(s, harness::default_chain_config());
  c.limiter_params.speed_profile = profile;
  return c;
}

// ---------------------------------------------------------------- fault injection

enum class FrameField { PedalTorque, CrankAngle, Cadence, WheelSpeed, Dt };
enum class Corruption { NaN, PosInf, NegInf, Huge };

inline std::string_view to_string(FrameField f) {
  switch (f) {
    case FrameField::PedalTorque:
      return "pedal_torque";
    case FrameField::CrankAngle:
      return "crank_angle";
    case FrameField::Cadence:
      return "cadence";
    case FrameField::WheelSpeed:
      return "wheel_speed";
    case FrameField::Dt:
      return "dt";
  }
  return "?";
}

inline std::string_view to_string(Corruption c) {
  switch (c) {
    case Corruption::NaN:
      return "nan";
    case Corruption::PosInf:
      return "pos_inf";
    case Corruption::NegInf:
      return "neg_inf";
    case Corruption::Huge:
      return "huge";
  }
  return "?";
}

inline double corrupt_value(Corruption c) {
  switch (c) {
    case Corruption::NaN:
      return std::numeric_limits<double>::quiet_NaN();
    case Corruption::PosInf:
      return std::numeric_limits<double>::infinity();
    case Corruption::NegInf:
      return -std::numeric_limits<double>::infinity();
    case Corruption::Huge:
      return 1e6;
  }
  return 0.0;
}

// The hazardous fault bit the limiter reports for a corrupted field.
inline law::SafetyFault fault_bit_for(FrameField f) {
  switch (f) {
    case FrameField::PedalTorque:
      return law::SafetyFault::kBadPedalTorque;
    case FrameField::CrankAngle:
      return law::SafetyFault::kBadCrankAngle;
    case FrameField::Cadence:
      return law::SafetyFault::kBadCadence;
    case FrameField::WheelSpeed:
      return law::SafetyFault::kBadWheelSpeed;
    case FrameField::Dt:
      return law::SafetyFault::kBadDt;
  }
  return law::SafetyFault::kNone;
}

// Wraps the simulator's sensor frame: on tick `at_tick` one field reads `value` instead of the
// sensor's reading (one corrupted sample: a bit flip, a broken wire read as full scale, a
// division by a zero period upstream). Every other tick passes the frame unchanged.
class FaultInjector {
 public:
  FaultInjector(FrameField field, double value, std::size_t at_tick) noexcept
      : field_(field), value_(value), at_tick_(at_tick) {}

  [[nodiscard]] sim::SensorFrame sense(const sim::Simulator& simulator,
                                       std::size_t tick) const noexcept {
    sim::SensorFrame f = simulator.sense();
    if (tick != at_tick_) return f;
    switch (field_) {
      case FrameField::PedalTorque:
        f.pedal_torque_nm = value_;
        break;
      case FrameField::CrankAngle:
        f.crank_angle_rad = value_;
        break;
      case FrameField::Cadence:
        f.cadence_rad_s = value_;
        break;
      case FrameField::WheelSpeed:
        f.wheel_speed_mps = value_;
        break;
      case FrameField::Dt:
        f.dt_s = value_;
        break;
    }
    return f;
  }

 private:
  FrameField field_;
  double value_;
  std::size_t at_tick_;
};

// ---------------------------------------------------------------- closed-loop ride

struct RideTick {
  law::AssistInput<flt::Numerics> input;
  harness::ChainOutput output;
  sim::Truth before;  // when the input was sensed
  sim::Truth after;   // after the command was applied for one tick
};

struct RideHooks {
  // Returns the frame the chain sees on tick i (default: the simulator's own).
  std::function<sim::SensorFrame(const sim::Simulator&, std::size_t)> frame;
  // Acts on the chain before tick i is stepped (e.g. a rider reset).
  std::function<void(harness::Chain&, std::size_t)> before_tick;
};

inline std::vector<RideTick> ride(const sim::Scenario& scenario, harness::Chain& chain,
                                  const RideHooks& hooks = {}) {
  std::vector<RideTick> ticks;
  ticks.reserve(static_cast<std::size_t>(std::llround(scenario.duration_s / scenario.dt_s)) + 1);
  sim::Simulator simulator(scenario);
  for (std::size_t i = 0; !simulator.done(); ++i) {
    RideTick t;
    t.before = simulator.truth();
    const sim::SensorFrame frame = hooks.frame ? hooks.frame(simulator, i) : simulator.sense();
    t.input = sim::to_assist_input(frame);
    if (hooks.before_tick) hooks.before_tick(chain, i);
    t.output = chain.step(t.input);
    simulator.step(t.output.motor_torque_nm);
    t.after = simulator.truth();
    ticks.push_back(t);
  }
  return ticks;
}

// First tick at or after time t_s (ticks.size() if none).
inline std::size_t tick_at(const std::vector<RideTick>& ticks, double t_s) {
  for (std::size_t i = 0; i < ticks.size(); ++i) {
    if (ticks[i].before.time_s >= t_s - 1e-9) return i;
  }
  return ticks.size();
}

// The first tick in [from, ticks.size()) from which `pred` holds until the end of the ride
// (ticks.size() if it does not hold at the last tick).
template <class Pred>
std::size_t holds_from(const std::vector<RideTick>& ticks, std::size_t from, Pred pred) {
  std::size_t first = ticks.size();
  for (std::size_t i = ticks.size(); i > from; --i) {
    if (!pred(ticks[i - 1])) break;
    first = i - 1;
  }
  return first;
}

}  // namespace ebike::test
