// Scenario: plain data describing one simulator run.
//
// Conventions
// - Units: SI, angles in rad (the TOML files give slopes in degrees; the loader converts).
// - Road slope > 0 uphill; headwind > 0 against the rider (negative = tailwind).
// - Piecewise tables: (x, y) breakpoints in increasing x, linear between them, held constant
//   outside; two points at the same x make a step. An empty table is 0 everywhere.
// - Time windows are [on_s, off_s). Assist-level changes hold from their time on.
// - The containers are filled before a run; the simulator only reads them (no allocation
//   while stepping).
#pragma once

#include "ebike/sim/bike.hpp"
#include "ebike/sim/rider.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace ebike::sim {

struct Breakpoint {
  double x = 0.0;
  double y = 0.0;
};

struct Piecewise {
  std::vector<Breakpoint> points;
  [[nodiscard]] double at(double x) const noexcept;
  // The same value as at(x) for a table sorted by x (is_sorted()), found from the segment
  // index of the previous call (cursor, 0 at first) instead of a scan from the front: per-tick
  // lookups with a slowly moving x cost a compare or two.
  [[nodiscard]] double at(double x, std::size_t& cursor) const noexcept;
  [[nodiscard]] bool is_sorted() const noexcept;
};

struct TimeWindow {
  double on_s = 0.0;
  double off_s = 0.0;
  [[nodiscard]] bool contains(double t_s) const noexcept { return t_s >= on_s && t_s < off_s; }
};

struct AssistChange {
  double time_s = 0.0;
  std::uint8_t level = 0;
};

enum class RoadAxis { Distance, Time };

struct Road {
  RoadAxis axis = RoadAxis::Distance;
  Piecewise slope_rad;  // x = distance_m or time_s
};

struct Events {
  std::vector<TimeWindow> brake;
  std::vector<TimeWindow> walk;
  std::vector<TimeWindow> rider_pause;  // no torque, crank still (freewheeling)
  std::vector<TimeWindow> backpedal;
  double rider_stop_s = std::numeric_limits<double>::infinity();  // sudden stop, for good
  std::vector<AssistChange> assist_level;  // before the first change: level 0
};

enum class TorqueSensorKind { Ideal, HoAdc, Gmm };
enum class WheelSpeedSensorKind { Ideal, Hall, Encoder };

struct SensorChoice {
  TorqueSensorKind torque = TorqueSensorKind::HoAdc;
  double torque_noise_v = 0.003;
  WheelSpeedSensorKind wheel_speed = WheelSpeedSensorKind::Hall;
  int hall_pole_pairs = 20;  // not in Ho; a typical direct-drive hub (docs/models.md)
  double hall_timeout_s = 0.5;
  int encoder_ppr = 243;  // Fan sec. 2.4
  double butterworth_cutoff_hz = 5.0;
  int pas_pulses_per_rev = 24;
  double pas_timeout_s = 0.5;
};

struct Scenario {
  std::string name = "unnamed";
  std::string bike_preset = "ho_70kg";
  BikeParams bike{};  // the preset with any overrides applied
  RiderParams rider{};
  Road road{};
  Piecewise headwind_mps{};  // x = time_s
  Events events{};
  SensorChoice sensors{};
  double initial_speed_mps = 0.0;
  double duration_s = 30.0;
  double dt_s = 1e-3;
  std::uint32_t seed = 1;
};

// Ho et al. sec. 4.1 built in code: 70 kg rider, 30 N·m mean rectified sine at 30 cpm, flat,
// no wind, 30 s. Matches core_float/scenarios/ho_30s_30cpm.toml.
[[nodiscard]] Scenario ho_30s_30cpm_scenario();

inline double Piecewise::at(double x, std::size_t& cursor) const noexcept {
  const std::size_t n = points.size();
  if (n == 0) return 0.0;
  if (std::isnan(x)) return at(x);  // no cursor for a NaN position: at()'s own result
  if (x <= points.front().x) return points.front().y;
  // at() stops at the first i with points[i + 1].x > x; for sorted x that is the one i with
  // (i == 0 or points[i].x <= x) and (i + 1 == n or points[i + 1].x > x), found from either side.
  std::size_t i = cursor < n ? cursor : n - 1;
  while (i + 1 < n && points[i + 1].x <= x) ++i;
  while (i > 0 && points[i].x > x) --i;
  cursor = i;
  if (i + 1 == n) return points[i].y;
  const Breakpoint& a = points[i];
  const Breakpoint& b = points[i + 1];
  return a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x);
}

}  // namespace ebike::sim
