// Fan's robust disturbance observer (ebike/{float,fixed}/laws/fan.hpp, FanDob): the design
// check of sec. 4.3, the check figures of sec. 4.4, the hill in the simulator, the saturation
// of Fig. 4.10, float/fixed equivalence, garbage inputs and the bumpless reset.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <vector>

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
constexpr double kG = 9.81;

// Fan eq (3.4): d = −C_sr·m·g·cos α − m·g·sin α.
double fan_disturbance_n(double mass_kg, double slope_rad) {
  return -0.0029 * mass_kg * kG * std::cos(slope_rad) - mass_kg * kG * std::sin(slope_rad);
}

Input pedalling_input(double speed_mps, double pedal_nm, double dt_s = 1e-3) {
  Input in{};
  in.pedal_torque_nm = pedal_nm;
  in.cadence_rad_s = 5.0;  // legs turning: the assist gate is open
  in.wheel_speed_mps = speed_mps;
  in.dt_s = dt_s;
  in.assist_level = 3;
  return in;
}

struct Ride {
  std::vector<double> time_s, rider_nm, voltage_v, d_hat_n, speed_mps, slope_rad;
};

// The float DOB in the Fan bike simulator (no limiter: at ≤ 4 m/s it would pass the command).
Ride ride_dob(const sim::Scenario& s) {
  flt::FanDob dob{flt::default_assist_params()};
  sim::Simulator sim{s};
  Ride r;
  while (!sim.done()) {
    auto in = sim::to_assist_input(sim.sense());
    in.assist_level = 3;
    const auto cmd = dob.step(in);
    sim.step(cmd.motor_torque_nm);
    const sim::Truth t = sim.truth();
    r.time_s.push_back(t.time_s);
    r.rider_nm.push_back(t.pedal_torque_nm);
    r.voltage_v.push_back(dob.input_voltage_v());
    r.d_hat_n.push_back(dob.disturbance_estimate_n());
    r.speed_mps.push_back(t.speed_mps);
    r.slope_rad.push_back(t.slope_rad);
  }
  return r;
}

double mean_between(const Ride& r, const std::vector<double>& x, double t0, double t1) {
  double sum = 0.0;
  int n = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (r.time_s[i] >= t0 && r.time_s[i] < t1) {
      sum += x[i];
      ++n;
    }
  }
  return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

class FanDobTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
};

// GIVEN the law's Q(s) = b²/(s+b)² with the default bandwidth b (Fan: 1/(s+1)²) and w_I(s) =
// (50s+0.25)/(55.56s+1) WHEN |Q(jω)|·|w_I(jω)| is evaluated on 20 001 log-spaced ω from 1e-4
// to 1e4 rad/s THEN it stays below 1 (Fan eq 4.22), with margin
TEST_F(FanDobTest, RobustStabilityConditionHoldsOnADenseGrid) {
  const double b = params_.fan_dob_bandwidth_rad_s;
  ASSERT_GT(b, 0.0);
  double worst = 0.0;
  for (int i = 0; i <= 20000; ++i) {
    const double w = std::pow(10.0, -4.0 + 8.0 * i / 20000.0);
    const std::complex<double> s{0.0, w};
    const std::complex<double> q = b * b / ((s + b) * (s + b));
    const std::complex<double> wi = (50.0 * s + 0.25) / (55.56 * s + 1.0);
    worst = std::max(worst, std::abs(q) * std::abs(wi));
    ASSERT_LT(std::abs(q), 1.0 / std::abs(wi)) << "w = " << w;
  }
  // The margin is smallest where |w_I| has nearly reached its 50/55.56 = 0.9 plateau while Q is
  // still ≈ 1: at ω = 0.1 rad/s, |w_I| = |0.25 + 5j|/|1 + 5.556j| = 0.887 and |Q| = 1/1.01.
  const std::complex<double> s01{0.0, 0.1};
  const double at_01 = std::abs(b * b / ((s01 + b) * (s01 + b))) *
                       std::abs((50.0 * s01 + 0.25) / (55.56 * s01 + 1.0));
  EXPECT_NEAR(at_01, 0.878, 0.001);
  EXPECT_LT(worst, at_01 + 0.01);
}

// Spectral radius of the Q-filter's transition matrix Φ = I + [[−g1, c12], [−c21, −c22]].
double q_filter_spectral_radius(double g1, double c12, double c21, double c22) {
  const double a = 1.0 - g1, b = c12, c = -c21, d = 1.0 - c22;
  const std::complex<double> disc =
      std::sqrt(std::complex<double>{(a - d) * (a - d) + 4.0 * b * c});
  return std::max(std::abs((a + d + disc) / 2.0), std::abs((a + d - disc) / 2.0));
}

// GIVEN the largest catalog bandwidth (10 rad/s) and late ticks up to 1 s WHEN the Q-filter is
// discretised in either core THEN its transition matrix stays stable (spectral radius < 1)
TEST_F(FanDobTest, QFilterStaysStableOnLateTicks) {
  for (const double dt : {1e-3, 0.05, 0.1, 0.27, 0.5, 0.99}) {
    const auto c = flt::fan_detail::q_filter_coeffs(10.0, dt);
    EXPECT_LT(q_filter_spectral_radius(c.g1, c.c12, c.c21, c.c22), 1.0) << "float, dt " << dt;
    const auto q =
        fixed::fan_detail::q_filter_coeffs(fixed::from_double<fixed::Numerics::AngularSpeed>(10.0),
                                           fixed::from_double<fixed::Numerics::Duration>(dt));
    EXPECT_LT(q_filter_spectral_radius(q.g1.to_double(), q.c12.to_double(), q.c21.to_double(),
                                       q.c22.to_double()),
              1.0)
        << "fixed, dt " << dt;
  }
}

// GIVEN the law's own ZOH discretisation of Q at 1 kHz WHEN its frequency response is evaluated up to
// Nyquist THEN the discrete Q also meets |Q(e^{jωh})|·|w_I(jω)| < 1 and has unit DC gain
TEST_F(FanDobTest, DiscretisedQFilterMeetsTheSameBound) {
  const double h = 1e-3;
  const auto c = flt::fan_detail::q_filter_coeffs(1.0, h);
  // x⁺ = Φx + Γu with Φ = I + [[−g1, c12], [−c21, −c22]], Γ = [g1, c21]ᵀ; Q = [1 0](zI − Φ)⁻¹Γ.
  const double p11 = 1.0 - c.g1, p12 = c.c12, p21 = -c.c21, p22 = 1.0 - c.c22;
  auto q_of = [&](std::complex<double> z) {
    const std::complex<double> a = z - p11, b = -p12, cc = -p21, d = z - p22;
    const std::complex<double> det = a * d - b * cc;
    return (d * c.g1 - b * c.c21) / det;
  };
  EXPECT_NEAR(std::abs(q_of(1.0)), 1.0, 1e-12);
  for (int i = 0; i <= 20000; ++i) {
    const double w = std::pow(10.0, -4.0 + (std::log10(kPi / h) + 4.0) * i / 20000.0);
    const std::complex<double> z = std::exp(std::complex<double>{0.0, w * h});
    const std::complex<double> s{0.0, w};
    const std::complex<double> wi = (50.0 * s + 0.25) / (55.56 * s + 1.0);
    ASSERT_LT(std::abs(q_of(z)) * std::abs(wi), 1.0) << "w = " << w;
    // Exact ZOH: the discrete response follows 1/(s+1)² closely below 10 rad/s.
    if (w < 10.0) {
      const std::complex<double> qc = 1.0 / ((s + 1.0) * (s + 1.0));
      ASSERT_LT(std::abs(q_of(z) - qc), 0.01 * std::max(std::abs(qc), 1e-3) + 1e-6) << w;
    }
  }
}

// GIVEN Fan's 65 kg rider + 30 kg bike on a 3° slope as an exact eq (3.15) plant with the nominal
// damping and a measured rider force B_v·v that holds 3 m/s WHEN the DOB has run 30 s THEN d̂ = eq (3.4)'s d = −51.47 N and
// U = |d|/N_n = 2.79 V (sec. 4.4), from the model, to the seed's printed precision
TEST_F(FanDobTest, ReproducesFansCheckFiguresOnTheNominalPlant) {
  const double mass_kg = 95.0 + 0.351 / (0.35 * 0.35);  // + J/r_F², as M_eq
  const double d_n = fan_disturbance_n(95.0, 3.0 * kPi / 180.0);
  EXPECT_NEAR(d_n, -51.47, 0.005);  // the seed's figure
  flt::FanDob dob{params_};
  double v = 3.0;
  const double dt = 1e-3;
  const double n_n = 10.0 * 0.258 / (0.4 * 0.35);
  for (int k = 0; k < 30000; ++k) {
    // The rider pushes B_v·v, measured exactly: with the motor cancelling d the speed holds, so the
    // nominal-mass mismatch (M_eq 112.9 vs 97.9 kg) never enters through an acceleration.
    const double rider_n = params_.fan_damping_n_s_m * v;
    const auto cmd = dob.step(pedalling_input(v, rider_n / params_.fan_rider_thrust_per_nm, dt));
    const double motor_n = cmd.motor_torque_nm / 0.35;
    v += dt * (motor_n + d_n + rider_n - params_.fan_damping_n_s_m * v) / mass_kg;
  }
  // Steady state of Q-filtered signals: d̂ → d exactly when P = P_n (B_v matches); the residual
  // is the Q transient, e^{−30}·31 ≈ 3e-12 of the step.
  EXPECT_NEAR(dob.disturbance_estimate_n(), d_n, 1e-3);
  EXPECT_NEAR(dob.input_voltage_v(), -d_n / n_n, 1e-4);
  EXPECT_NEAR(dob.input_voltage_v(), 2.79, 0.005);
  EXPECT_NEAR(n_n, 18.43, 0.005);
}

// GIVEN a hold-speed rider at 3 m/s on Fan's bike WHEN the DOB assists on the flat and on a 3° hill
// THEN the rider's mean torque on the hill settles within 10 % of the hill's own torque (29 N·m at the
// crank) of the flat-road value, and the motor input stays inside 0-5 V near (|d| + F_aero)/N_n
TEST_F(FanDobTest, HillFeelsFlatWithinTheMotorLimit) {
  const auto flat = ride_dob(test::ScenarioBuilder("hill_3deg")
                                 .slope_deg(0.0)
                                 .hold_speed_mps(3.0)
                                 .initial_speed_mps(3.0)
                                 .duration_s(40.0)
                                 .build());
  const auto hill = ride_dob(test::ScenarioBuilder("hill_3deg")
                                 .slope_deg(3.0)
                                 .hold_speed_mps(3.0)
                                 .initial_speed_mps(3.0)
                                 .duration_s(40.0)
                                 .build());
  const double flat_nm = mean_between(flat, flat.rider_nm, 30.0, 40.0);
  const double hill_nm = mean_between(hill, hill.rider_nm, 30.0, 40.0);
  // Gravity on 3° at the crank: m g sin α × r_R / chain ratio = 48.8 N × 0.3/0.5 = 29.3 N·m.
  const double hill_share_nm = 95.0 * kG * std::sin(3.0 * kPi / 180.0) * 0.30 / 0.5;
  EXPECT_LT(std::abs(hill_nm - flat_nm), 0.1 * hill_share_nm) << flat_nm << " " << hill_nm;
  const double u_v = mean_between(hill, hill.voltage_v, 30.0, 40.0);
  const double v = mean_between(hill, hill.speed_mps, 30.0, 40.0);
  // Not in the nominal model: Ho's air drag kept by the sim preset (docs/models.md).
  const double aero_n = 0.5 * 1.2258 * 0.4 * 0.645 * v * v;
  const double expected_v = (-fan_disturbance_n(95.0, 3.0 * kPi / 180.0) + aero_n) / 18.428571;
  EXPECT_LT(*std::max_element(hill.voltage_v.begin() + 20000, hill.voltage_v.end()), 5.0);
  // The sim's losses differ from the nominal B_v only in C_dr (0.1004 vs 0.1) and J (in
  // accelerations only): 0.0004 × 3 m/s / N_n = 7e-5 V; the rider's ripple averages out.
  EXPECT_NEAR(u_v, expected_v, 0.05) << v;
}

// GIVEN an 8° hill from 5 s to 25 s (d = −132 N: 7.2 V > 5 V) WHEN the DOB assists THEN the input
// saturates at 5 V on the hill, and after it the saturation model lets U leave 5 V within 2.5 s and
// fall below 1 V within 6 s (Q's step response e^{−t}(1+t), docs/observer-laws.md): no windup
TEST_F(FanDobTest, SaturatesCleanlyBeyondTheMotorLimit) {
  const auto r = ride_dob(
      test::ScenarioBuilder("hill_3deg")
          .slope_profile_deg({{0.0, 0.0}, {5.0, 0.0}, {5.0, 8.0}, {25.0, 8.0}, {25.0, 0.0}})
          .hold_speed_mps(3.0)
          .initial_speed_mps(3.0)
          .duration_s(40.0)
          .build());
  double first_below_5 = -1.0, first_below_1 = -1.0;
  for (std::size_t i = 0; i < r.time_s.size(); ++i) {
    const double t = r.time_s[i];
    ASSERT_LE(r.voltage_v[i], 5.0);
    ASSERT_GE(r.voltage_v[i], 0.0);
    if (t > 15.0 && t < 25.0) {
      ASSERT_DOUBLE_EQ(r.voltage_v[i], 5.0) << t;
    }
    if (t > 25.0 && first_below_5 < 0.0 && r.voltage_v[i] < 5.0) first_below_5 = t;
    if (t > 25.0 && first_below_1 < 0.0 && r.voltage_v[i] < 1.0) first_below_1 = t;
  }
  ASSERT_GT(first_below_5, 0.0);
  ASSERT_GT(first_below_1, 0.0);
  EXPECT_LT(first_below_5 - 25.0, 2.5);
  EXPECT_LT(first_below_1 - 25.0, 6.0);
  // While saturated the observer still sees (at least) the true disturbance: no integrator ran off.
  const double d_true = fan_disturbance_n(95.0, 8.0 * kPi / 180.0);
  const double d_hat = mean_between(r, r.d_hat_n, 20.0, 25.0);
  EXPECT_LT(d_hat, d_true * 0.95);
  EXPECT_GT(d_hat, d_true * 1.5);  // the drive's speed envelope adds at most ~30 N at 3 m/s
}

// Inputs of a mixed ride for the equivalence check: pedalling with a half-sine stroke on a speed that
// follows a simple plant, a stop, back-pedalling, level 0 and a restart.
std::vector<Input> mixed_inputs() {
  std::vector<Input> out;
  double theta = 0.3, v = 2.0;
  for (int k = 0; k < 40000; ++k) {
    const double t = k * 1e-3;
    Input in{};
    in.dt_s = 1e-3;
    in.assist_level = (t > 30.0 && t < 32.0) ? 0 : 3;
    double cadence = 4.0 + 0.5 * std::sin(0.3 * t);
    if (t > 20.0 && t < 23.0) cadence = 0.0;   // stop
    if (t > 25.0 && t < 26.0) cadence = -2.0;  // backwards
    theta = std::fmod(theta + cadence * 1e-3 + 2.0 * kPi, 2.0 * kPi);
    in.crank_angle = theta;
    in.cadence_rad_s = cadence;
    in.pedal_torque_nm = cadence > 0.0 ? 25.0 * std::abs(std::sin(theta)) : 0.0;
    const double slope = t > 10.0 ? 3.0 * kPi / 180.0 : 0.0;
    v += 1e-3 * (in.pedal_torque_nm * 1.6667 + fan_disturbance_n(95.0, slope) - 1.5 * v) / 98.0;
    v = std::max(v, 0.0);
    in.wheel_speed_mps = v;
    out.push_back(in);
  }
  return out;
}

// GIVEN the mixed ride WHEN the float DOB (on the parameters the fixed law holds) and the fixed DOB
// see the same inputs THEN every output sample agrees within the bound derived below
TEST_F(FanDobTest, FloatAndFixedAgree) {
  // Tolerance: the fixed Q-filter states stick where an increment rounds to zero:
  // x2 (Q8_23 m/s²) within 0.5 LSB / c22 (2e-3 at 1 ms) = 250 LSB = 3.0e-5 m/s² → ×M_eq 113 =
  // 3.4e-3 N; x1 within 0.5 LSB / c12 (1e-3) = 6e-5 m/s → ×B_v = 9e-5 N; the force filter (Q8_23 N)
  // 6e-5 N: a bias b ≤ 3.6e-3 N in d̂. Replayed open loop, the law's own feedback (U → observer,
  // 1/(1 − Q) ≈ 1/(2s) at low frequency) integrates that bias at ½ per second: ≤ b·T/2 = 7.2e-2 N
  // over the 40 s ride, × r_F 0.35 = 2.5e-2 N·m; output and U rounding 7.7e-7 N·m. Bound 2.5e-2.
  const auto fp = fixed::host::to_fixed(params_);
  flt::FanDob f{fixed::host::to_double(fp)};
  fixed::FanDob x{fp};
  double worst = 0.0;
  for (const Input& in : mixed_inputs()) {
    const double a = f.step(in).motor_torque_nm;
    const double b = x.step(fixed::host::to_fixed(in)).motor_torque_nm.to_double();
    worst = std::max(worst, std::abs(a - b));
  }
  EXPECT_LT(worst, 2.5e-2);
  RecordProperty("worst_nm", std::to_string(worst));
}

// GIVEN NaN, ±inf and huge inputs WHEN either DOB steps THEN the output is finite and in [0, rated]
TEST_F(FanDobTest, GarbageInputsGiveBoundedOutput) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  constexpr double inf = std::numeric_limits<double>::infinity();
  const double values[] = {nan, inf, -inf, 1e300, -1e300, 0.0, 3.0};
  flt::FanDob f{params_};
  fixed::FanDob x{fixed::host::to_fixed(params_)};
  for (double a : values)
    for (double b : values)
      for (double c : values)
        for (double dt : {nan, inf, -1.0, 1e-3, 0.5}) {
          Input in = pedalling_input(a, b, dt);
          in.cadence_rad_s = c;
          const double of = f.step(in).motor_torque_nm;
          const double ox = x.step(fixed::host::to_fixed(in)).motor_torque_nm.to_double();
          ASSERT_TRUE(std::isfinite(of));
          ASSERT_GE(of, 0.0);
          ASSERT_LE(of, params_.rated_torque_nm);
          ASSERT_GE(ox, 0.0);
          ASSERT_LE(ox, params_.rated_torque_nm);
        }
}

// GIVEN a seed of 10 N·m at 3 m/s WHEN the DOB takes over THEN its first output is the seed's
// 10 N·m and it leaves it smoothly: d̂ starts at −10 N·m / r_F, and with no rider at a constant 3 m/s
// the observer then sees B_v·v = 4.6 N less disturbance through Q, whose step response starts as
// t²/2: after 0.1 s at most 4.6 N × 0.005 × r_F 0.35 = 8e-3 N·m away
TEST_F(FanDobTest, ResetIsBumpless) {
  law::AssistSeed<flt::Numerics> seed{};
  seed.last_command.motor_torque_nm = 10.0;
  seed.last_input = pedalling_input(3.0, 0.0);
  flt::FanDob f{params_};
  fixed::FanDob x{fixed::host::to_fixed(params_)};
  for (int k = 0; k < 500; ++k) {
    f.step(pedalling_input(5.0, 20.0));  // some other history first
    x.step(fixed::host::to_fixed(pedalling_input(5.0, 20.0)));
  }
  f.reset(seed);
  x.reset(fixed::host::to_fixed(seed));
  const double first = f.step(seed.last_input).motor_torque_nm;
  // One tick: the force filter moves by g1·B_v·v ≈ (h²/2)·4.6 N, seen through the blend weight
  // dt × 5/s and r_F.
  EXPECT_NEAR(first, 10.0, 0.5e-6 * params_.fan_damping_n_s_m * 3.0 * 0.35 * 5e-3 * 1.01);
  EXPECT_NEAR(x.step(fixed::host::to_fixed(seed.last_input)).motor_torque_nm.to_double(), 10.0,
              1e-5);
  for (int k = 1; k < 100; ++k) {
    ASSERT_NEAR(f.step(seed.last_input).motor_torque_nm, 10.0, 8e-3) << k;
    ASSERT_NEAR(x.step(fixed::host::to_fixed(seed.last_input)).motor_torque_nm.to_double(), 10.0,
                8e-3 + 1e-5)
        << k;
  }
}

}  // namespace
}  // namespace ebike
