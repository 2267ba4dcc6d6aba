// Fan's repetitive controllers on the 3° hill of sec. 5.5 (core_float/scenarios/hill_3deg.toml, the
// power-limited half-sine rider): the steady-state velocity ripple with full control effort against
// DC-only assist (the same law with fan_rc_effort = 0), with the rider's torque and energy.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "ebike/float/laws/defaults.hpp"
#include "ebike/float/laws/fan.hpp"
#include "ebike/sim/simulator.hpp"
#include "scenario_builders.hpp"

namespace ebike {
namespace {

struct RideSummary {
  double speed_ripple_mps = 0.0;  // std of v about its one-revolution centred mean
  double speed_std_mps = 0.0;     // plain std over the window (includes the slow drift)
  double mean_speed_mps = 0.0;
  double mean_rider_nm = 0.0;
  double rider_energy_j = 0.0;  // over the window
  double motor_energy_j = 0.0;
};

constexpr double kWindowStartS = 30.0;  // hill from 10 s; 20 s to settle
constexpr double kRideS = 50.0;
constexpr double kPi = 3.14159265358979323846;

// The pedalling ripple is what the repetitive controllers act on: the speed's deviation from its
// local mean over one crank revolution (Fan eq 5.9's F_fluct, applied to the speed). Its plain
// standard deviation also holds the slow drift of the ride (the rider settling through the 10 s
// low-pass of (5.20)), which is there with DC-only assist too and is reported separately.
double one_turn_ripple(const std::vector<double>& crank_unwrapped, const std::vector<double>& v) {
  std::vector<double> prefix(v.size() + 1, 0.0);
  for (std::size_t i = 0; i < v.size(); ++i) prefix[i + 1] = prefix[i] + v[i];
  std::size_t lo = 0, hi = 0;
  double ss = 0.0;
  int n = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    while (crank_unwrapped[i] - crank_unwrapped[lo] > kPi) ++lo;
    while (hi < v.size() && crank_unwrapped[hi] - crank_unwrapped[i] <= kPi) ++hi;
    if (crank_unwrapped[i] - crank_unwrapped.front() < kPi ||
        crank_unwrapped.back() - crank_unwrapped[i] < kPi)
      continue;  // a whole turn on both sides only
    const double mean = (prefix[hi] - prefix[lo]) / static_cast<double>(hi - lo);
    ss += (v[i] - mean) * (v[i] - mean);
    ++n;
  }
  return std::sqrt(ss / n);
}

template <class Law>
RideSummary ride(double effort) {
  auto p = flt::default_assist_params();
  p.fan_rc_effort = effort;
  Law law{p};
  sim::Simulator sim{test::ScenarioBuilder("hill_3deg").duration_s(kRideS).build()};
  std::vector<double> v, crank;
  double torque_sum = 0.0, e_rider0 = 0.0, e_motor0 = 0.0, unwrapped = 0.0, prev_angle = 0.0;
  sim::Truth last{};
  while (!sim.done()) {
    auto in = sim::to_assist_input(sim.sense());
    in.assist_level = 3;
    sim.step(law.step(in).motor_torque_nm);
    last = sim.truth();
    double d = last.crank_angle_rad - prev_angle;
    if (d < -kPi) d += 2.0 * kPi;
    unwrapped += d;
    prev_angle = last.crank_angle_rad;
    if (last.time_s < kWindowStartS) {
      e_rider0 = last.rider_energy_j;
      e_motor0 = last.motor_energy_j;
      continue;
    }
    v.push_back(last.speed_mps);
    crank.push_back(unwrapped);
    torque_sum += last.pedal_torque_nm;
  }
  const auto n = static_cast<double>(v.size());
  double sv = 0.0, svv = 0.0;
  for (double x : v) {
    sv += x;
    svv += x * x;
  }
  RideSummary s;
  s.speed_ripple_mps = one_turn_ripple(crank, v);
  s.mean_speed_mps = sv / n;
  s.speed_std_mps = std::sqrt(std::max(0.0, svv / n - s.mean_speed_mps * s.mean_speed_mps));
  s.mean_rider_nm = torque_sum / n;
  s.rider_energy_j = last.rider_energy_j - e_rider0;
  s.motor_energy_j = last.motor_energy_j - e_motor0;
  return s;
}

std::string describe(const RideSummary& s) {
  char buf[240];
  std::snprintf(buf, sizeof buf,
                "ripple %.4f m/s (std %.4f), mean %.3f m/s, rider %.2f N·m, rider %.0f J, "
                "motor %.0f J",
                s.speed_ripple_mps, s.speed_std_mps, s.mean_speed_mps, s.mean_rider_nm,
                s.rider_energy_j, s.motor_energy_j);
  return buf;
}

class FanScenarioTest : public ::testing::Test {};

// GIVEN Fan's hill ride WHEN the time-domain RC runs with full effort THEN the steady-state speed
// ripple is at most 20 % of the DC-only assist's (issue 6: ≥ 80 % reduction)
TEST_F(FanScenarioTest, TimeDomainRcCutsTheRippleByEightyPercent) {
  const RideSummary dc = ride<flt::FanRepetitiveTime>(0.0);
  const RideSummary rc = ride<flt::FanRepetitiveTime>(1.0);
  RecordProperty("dc_only", describe(dc));
  RecordProperty("full_effort", describe(rc));
  std::printf("rc_time DC-only: %s\nrc_time full:    %s\n", describe(dc).c_str(),
              describe(rc).c_str());
  EXPECT_LE(rc.speed_ripple_mps, 0.2 * dc.speed_ripple_mps);
}

// GIVEN Fan's hill ride WHEN the pedal-angle RC runs with full effort THEN the steady-state speed
// ripple is at most 20 % of the DC-only (box-car) assist's
TEST_F(FanScenarioTest, PedalAngleRcCutsTheRippleByEightyPercent) {
  const RideSummary dc = ride<flt::FanRepetitiveAngle>(0.0);
  const RideSummary rc = ride<flt::FanRepetitiveAngle>(1.0);
  RecordProperty("dc_only", describe(dc));
  RecordProperty("full_effort", describe(rc));
  std::printf("rc_angle DC-only: %s\nrc_angle full:    %s\n", describe(dc).c_str(),
              describe(rc).c_str());
  EXPECT_LE(rc.speed_ripple_mps, 0.2 * dc.speed_ripple_mps);
}

}  // namespace
}  // namespace ebike
