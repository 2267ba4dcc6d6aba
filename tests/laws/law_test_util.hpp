// Helpers shared by the law tests: input builders, a rider scenario and the float-vs-fixed
// spot check.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/laws/all.hpp"
#include "ebike/float/laws/all.hpp"

namespace ebike::law_test {

using FInput = law::AssistInput<flt::Numerics>;
using FSeed = law::AssistSeed<flt::Numerics>;
inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;
inline constexpr double kBinRad = kTwoPi / 128.0;

inline FInput input(double torque_nm, double angle_rad, double cadence_rad_s,
                    double speed_mps = 5.0, std::uint8_t level = 3, double dt_s = 1e-3) {
  FInput in{};
  in.pedal_torque_nm = torque_nm;
  in.crank_angle = angle_rad;
  in.cadence_rad_s = cadence_rad_s;
  in.wheel_speed_mps = speed_mps;
  in.dt_s = dt_s;
  in.assist_level = level;
  return in;
}

// Ho et al. Fig. 1b: rectified-sine pedal torque T = peak·|sin θ| at constant cadence, from
// angle 0, for `steps` ticks of dt_s.
struct Scenario {
  double peak_nm = 47.0;
  double cadence_rad_s = 6.0;
  double speed_mps = 5.0;
  double dt_s = 1e-3;
  std::uint8_t level = 3;
  double start_angle_rad = 0.0;
  std::size_t steps = 3000;
};

inline std::vector<FInput> make_scenario(const Scenario& s) {
  std::vector<FInput> out;
  out.reserve(s.steps);
  for (std::size_t k = 0; k < s.steps; ++k) {
    const double angle =
        std::fmod(s.start_angle_rad + s.cadence_rad_s * s.dt_s * static_cast<double>(k), kTwoPi);
    out.push_back(input(s.peak_nm * std::abs(std::sin(angle)), angle, s.cadence_rad_s, s.speed_mps,
                        s.level, s.dt_s));
  }
  return out;
}

// A ride that exercises every branch: pedalling, a level change, a stop, backward pedalling,
// walk, and a restart.
inline std::vector<FInput> make_mixed_ride() {
  std::vector<FInput> out;
  Scenario s;
  for (auto& in : make_scenario(s)) out.push_back(in);
  double angle = out.back().crank_angle;
  for (int k = 0; k < 700; ++k)
    out.push_back(input(5.0, angle, 0.0, 3.0, 3));  // stop, foot on pedal
  for (int k = 0; k < 300; ++k) {
    angle -= 3.0e-3;
    out.push_back(input(2.0, angle, -3.0, 2.0, 3));  // backwards
  }
  for (int k = 0; k < 300; ++k) {
    auto in = input(0.0, angle, 0.0, 1.0, 2);
    in.walk = true;
    out.push_back(in);
  }
  s.level = 5;
  s.peak_nm = 80.0;
  s.cadence_rad_s = 9.0;
  s.start_angle_rad = angle;
  s.speed_mps = 0.3;
  for (auto& in : make_scenario(s)) out.push_back(in);
  return out;
}

// Runs the float law and its fixed twin on the same inputs; returns the largest |difference|.
// float_params may be fixed::host::to_double(to_fixed(params)), which separates the
// arithmetic error of the fixed law from the representation error of its parameters.
template <class Pair>
double max_twin_difference(const flt::AssistParams& float_params, const flt::AssistParams& params,
                           const std::vector<FInput>& inputs) {
  typename Pair::float_law f{float_params};
  typename Pair::fixed_law x{fixed::host::to_fixed(params)};
  double worst = 0.0;
  for (const auto& in : inputs) {
    const double a = f.step(in).motor_torque_nm;
    const double b = fixed::host::to_double(x.step(fixed::host::to_fixed(in))).motor_torque_nm;
    worst = std::max(worst, std::abs(a - b));
  }
  return worst;
}

// The float params as the fixed core holds them (each rounded to its Q format).
inline flt::AssistParams round_trip(const flt::AssistParams& p) {
  return fixed::host::to_double(fixed::host::to_fixed(p));
}

template <class FloatLaw, class FixedLaw>
using Pair = fixed::host::LawPair<FloatLaw, FixedLaw>;

// Steps a law over inputs, returns the outputs.
template <class Law>
std::vector<double> run(Law& law, const std::vector<FInput>& inputs) {
  std::vector<double> out;
  out.reserve(inputs.size());
  for (const auto& in : inputs) out.push_back(law.step(in).motor_torque_nm);
  return out;
}

}  // namespace ebike::law_test
