// Fan's pedal-angle-domain repetitive controller (FanRepetitiveAngle, sec. 5.4): the q-filter design
// check (5.16) against r(q) (5.29), float/fixed equivalence in a closed-loop ride, garbage inputs,
// the restart on back-pedalling and the bumpless reset.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/laws/fan.hpp"
#include "ebike/float/laws/defaults.hpp"
#include "ebike/float/laws/fan.hpp"
#include "ebike/sim/simulator.hpp"
#include "scenario_builders.hpp"

namespace ebike {
namespace {

using Input = law::AssistInput<flt::Numerics>;
constexpr double kPi = 3.14159265358979323846;

// Eq (5.30) on the unit circle: (2cos 2ω + 2·0.6968 cos ω + 2.181)/norm.
double q_filter(double w, double norm) {
  return (2.0 * std::cos(2.0 * w) + 2.0 * 0.6968 * std::cos(w) + 2.181) / norm;
}
// Eq (5.29): r(q) = 1.6(q − 0.5)/(q − 0.2).
double r_mag(double w) {
  const std::complex<double> z = std::exp(std::complex<double>{0.0, w});
  return std::abs(1.6 * (z - 0.5) / (z - 0.2));
}

Input pedalling(double angle, double cadence, double speed, double torque) {
  Input in{};
  in.dt_s = 1e-3;
  in.assist_level = 3;
  in.crank_angle = angle;
  in.cadence_rad_s = cadence;
  in.wheel_speed_mps = speed;
  in.pedal_torque_nm = torque;
  return in;
}

class FanRepetitiveAngleTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
};

// GIVEN q of eq (5.30) normalised to q(1) = 1 (taps / 5.5746) WHEN |q(e^{jω})| and 1/|r(e^{jω})| are
// compared on 100 001 points of [0, π] THEN (5.16) holds to the precision of the printed taps: both
// sides are 1 at DC and 1 − c ω² near it, c = 0.8425 for q and 0.84375 for 1/|r|, so the 4-digit taps
// overshoot by 0.00125 ω² ≤ 1.2e-2 at most; at π it is 1.8e-5. With the printed divisor 5.574 it
// fails at DC outright (q(1) = 1.0001 > 1/|r(1)| = 1), which is why the law normalises
TEST_F(FanRepetitiveAngleTest, QFilterSatisfiesTheRobustCondition) {
  for (int i = 0; i <= 100000; ++i) {
    const double w = kPi * i / 100000.0;
    ASSERT_LE(std::abs(q_filter(w, 5.5746)), 1.0 / r_mag(w) + 0.00125 * w * w + 1e-12) << w;
  }
  EXPECT_NEAR(q_filter(0.0, 5.5746), 1.0, 1e-12);
  EXPECT_GT(q_filter(0.0, 5.574), 1.0 / r_mag(0.0));
  EXPECT_NEAR(r_mag(0.0), 1.0, 1e-12);
}

// GIVEN the float law closed-loop on the 3° hill with a pause and back-pedalling WHEN its inputs are
// replayed into the fixed law THEN every output sample agrees within the bound derived below
TEST_F(FanRepetitiveAngleTest, FloatAndFixedAgreeOnAClosedLoopRide) {
  // Tolerance per sector sample (formats in ebike/fixed/laws/fan.hpp): the high-pass chain in Q4_27
  // rounds 2 × 4 times 0.5 LSB (3.0e-8 m/s), e, A·e and the q-filter taps in Q1_30 add 4 × 4.7e-10;
  // × 1/b_c (3.6e3 N per m/s) = 1.15e-4 N; the u-taps and the mean removal (Q8_23, Q16_15/32) 7e-7 N.
  // The memory repeats an error once per turn through q (|q| ≤ 1) and the mean removal (which only
  // takes out its DC), so over the ≤ 25 turns between restarts on this ride they add at most
  // linearly: 25 × 1.16e-4 = 2.9e-3 N; γ (series in Q1_30, ≤ 2e-6 relative) × 92 N = 1.8e-4 N; the
  // box-car DC 1.5e-5 N: 3.1e-3 N × r_F 0.35 = 1.1e-3 N·m. Bound 1.5e-3 N·m.
  const auto fp = fixed::host::to_fixed(params_);
  flt::FanRepetitiveAngle f{fixed::host::to_double(fp)};
  fixed::FanRepetitiveAngle x{fp};
  sim::Simulator sim{test::ScenarioBuilder("hill_3deg")
                         .duration_s(40.0)
                         .pause(15.0, 16.0)
                         .backpedal(25.0, 25.5)
                         .build()};
  double worst = 0.0;
  while (!sim.done()) {
    auto in = sim::to_assist_input(sim.sense());
    in.assist_level = 3;
    const double a = f.step(in).motor_torque_nm;
    const double b = x.step(fixed::host::to_fixed(in)).motor_torque_nm.to_double();
    worst = std::max(worst, std::abs(a - b));
    sim.step(a);
  }
  EXPECT_LT(worst, 1.5e-3);
  RecordProperty("worst_nm", std::to_string(worst));
}

// GIVEN NaN, ±inf and huge inputs WHEN either law steps THEN the output is finite and in [0, rated]
TEST_F(FanRepetitiveAngleTest, GarbageInputsGiveBoundedOutput) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  constexpr double inf = std::numeric_limits<double>::infinity();
  const double values[] = {nan, inf, -inf, 1e300, -1e300, 0.0, 3.0};
  flt::FanRepetitiveAngle f{params_};
  fixed::FanRepetitiveAngle x{fixed::host::to_fixed(params_)};
  double angle = 0.0;
  for (double a : values)
    for (double b : values)
      for (double c : values)
        for (double dt : {nan, inf, -1.0, 1e-3, 0.5}) {
          angle += 0.21;
          Input in = pedalling(angle, c, a, b);
          in.dt_s = dt;
          const double of = f.step(in).motor_torque_nm;
          const double ox = x.step(fixed::host::to_fixed(in)).motor_torque_nm.to_double();
          ASSERT_TRUE(std::isfinite(of));
          ASSERT_GE(of, 0.0);
          ASSERT_LE(of, params_.rated_torque_nm);
          ASSERT_GE(ox, 0.0);
          ASSERT_LE(ox, params_.rated_torque_nm);
        }
}

// GIVEN a steady stroke that has filled the box-car WHEN the crank steps backwards THEN the output is
// 0 at once (not pedalling forward) and the DC assist builds up again from an empty box-car
TEST_F(FanRepetitiveAngleTest, BackpedallingRestartsTheHistory) {
  flt::FanRepetitiveAngle f{params_};
  double angle = 0.0;
  double out = 0.0;
  for (int k = 0; k < 4000; ++k) {  // 2.5 turns at 4 rad/s, constant 20 N·m
    angle += 4.0e-3;
    out = f.step(pedalling(angle, 4.0, 3.0, 20.0)).motor_torque_nm;
  }
  // DC only (constant speed: e = 0): k_assist × F_h × r_F = 20 × 1.6667 × 0.35 = 11.67 N·m.
  const double r_f = params_.fan_motor_nm_per_v / params_.fan_thrust_per_volt_n_v;
  EXPECT_NEAR(out, 20.0 * params_.fan_rider_thrust_per_nm * r_f, 1e-9);
  angle -= 0.3;
  EXPECT_EQ(f.step(pedalling(angle, -2.0, 3.0, 0.0)).motor_torque_nm, 0.0);
  // Forward again: the repetitive memory is gone, so at constant speed the output is at most the DC of
  // the new turn's box-car (the same rider force), never more.
  for (int k = 0; k < 200; ++k) {
    angle += 4.0e-3;
    EXPECT_LE(f.step(pedalling(angle, 4.0, 3.0, 20.0)).motor_torque_nm,
              20.0 * params_.fan_rider_thrust_per_nm * r_f + 1e-9);
  }
}

// GIVEN a seed of 12 N·m WHEN the law takes over from a standstill history THEN the first output is the
// seed's torque blended by one tick (weight dt × 5/s) towards its own (0 until the first sector)
TEST_F(FanRepetitiveAngleTest, ResetIsBumpless) {
  law::AssistSeed<flt::Numerics> seed{};
  seed.last_command.motor_torque_nm = 12.0;
  seed.last_input = pedalling(1.0, 4.0, 3.0, 20.0);
  flt::FanRepetitiveAngle f{params_};
  fixed::FanRepetitiveAngle x{fixed::host::to_fixed(params_)};
  f.reset(seed);
  x.reset(fixed::host::to_fixed(seed));
  const double a = f.step(seed.last_input).motor_torque_nm;
  const double b = x.step(fixed::host::to_fixed(seed.last_input)).motor_torque_nm.to_double();
  EXPECT_NEAR(a, 12.0 * (1.0 - 5.0 * 1e-3), 1e-9);
  EXPECT_NEAR(b, a, 1e-5);
}

}  // namespace
}  // namespace ebike
