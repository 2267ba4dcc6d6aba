// Fan's time-domain repetitive controller (FanRepetitiveTime, eq 5.21): closed-loop poles over the
// design range of ω_h, float/fixed equivalence in a closed-loop ride, garbage inputs, reset.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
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
using Poly = std::vector<double>;  // ascending powers of q⁻¹
constexpr double kPi = 3.14159265358979323846;

Poly mul(const Poly& a, const Poly& b) {
  Poly out(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) out[i + j] += a[i] * b[j];
  return out;
}
Poly add(Poly a, const Poly& b) {
  if (a.size() < b.size()) a.resize(b.size(), 0.0);
  for (std::size_t i = 0; i < b.size(); ++i) a[i] += b[i];
  return a;
}

// Roots of c[0] z^n + c[1] z^(n−1) + … + c[n] (Durand-Kerner; degree 5 here).
std::vector<std::complex<double>> roots(const Poly& c) {
  const std::size_t n = c.size() - 1;
  std::vector<std::complex<double>> r(n);
  for (std::size_t i = 0; i < n; ++i) r[i] = std::pow(std::complex<double>{0.4, 0.9}, i);
  auto eval = [&](std::complex<double> z) {
    std::complex<double> p = 0.0;
    for (double ci : c) p = p * z + ci / c[0];
    return p;
  };
  for (int it = 0; it < 500; ++it) {
    for (std::size_t i = 0; i < n; ++i) {
      std::complex<double> den = 1.0;
      for (std::size_t j = 0; j < n; ++j)
        if (j != i) den *= r[i] - r[j];
      r[i] -= eval(r[i]) / den;
    }
  }
  return r;
}

class FanRepetitiveTimeTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
};

// GIVEN the law's discrete design at T_s = 0.1 s (P = b_o q⁻¹/(1 − p_o q⁻¹), Tustin C_bpf, C_R of eq
// 5.21) WHEN the closed-loop characteristic polynomial (1 − p_o q⁻¹)[(1 − 2c q⁻¹ + q⁻²) D_bpf +
// K_rr b_o (1 − a q⁻¹) q⁻¹ N_bpf] is solved for 200 ω_h from π/40 to π/5 THEN all five poles lie
// inside the unit circle, one at p_o (at Fan's T_s = 0.1 s: 0.9986, his Fig. 5.5 says 0.9987)
TEST_F(FanRepetitiveTimeTest, ClosedLoopPolesInsideUnitCircle) {
  {
    auto fan = params_;
    fan.fan_rc_sample_s = 0.1;  // Fan's T_s: his open-loop pole 0.9987
    EXPECT_NEAR(flt::FanRepetitiveTime{fan}.plant_pole(), 0.9987, 1e-4);
  }
  const flt::FanRepetitiveTime law{params_};
  const double p_o = law.plant_pole();
  const double b_o = law.plant_gain_mps_per_n();
  EXPECT_NEAR(
      p_o,
      std::exp(-params_.fan_damping_n_s_m / params_.fan_equiv_mass_kg * params_.fan_rc_sample_s),
      1e-12);
  const auto& s1 = law.bpf_first();
  const auto& s2 = law.bpf_second();
  const double g = flt::fan_detail::kBandPassGain;
  const Poly n_bpf = mul({g * s1.n0, g * (s1.n_sum - s1.n0)}, {s2.n0, s2.n_sum - s2.n0});
  const Poly d_bpf = mul({1.0, s1.d1}, {1.0, s2.d1});
  double worst = 0.0;
  for (int i = 0; i < 200; ++i) {
    const double wh = kPi / 40.0 + (kPi / 5.0 - kPi / 40.0) * i / 199.0;
    const double c = std::cos(wh);
    const double k_rr = (2.0 * c - 1.0) / b_o;
    const double a = 0.75 / (2.0 * c - 1.0);
    const Poly im = {1.0, -2.0 * c, 1.0};
    const Poly loop = mul(mul({0.0, k_rr * b_o}, {1.0, -a}), n_bpf);
    const Poly ch = mul({1.0, -p_o}, add(mul(im, d_bpf), loop));
    ASSERT_EQ(ch.size(), 6U);  // five poles, as Fan counts them
    bool has_plant_pole = false;
    for (const auto& z : roots(ch)) {
      worst = std::max(worst, std::abs(z));
      ASSERT_LT(std::abs(z), 1.0) << "w_h = " << wh << " z = " << z;
      if (std::abs(z - p_o) < 1e-6) has_plant_pole = true;
    }
    EXPECT_TRUE(has_plant_pole) << wh;
  }
  RecordProperty("max_pole_modulus", std::to_string(worst));
}

// GIVEN a pedalling input at cadence ω WHEN the law samples THEN ω_h = 2ω·T_s rad/sample, bounded to
// the design range [π/40, π/5]
TEST_F(FanRepetitiveTimeTest, HarmonicIsTwiceThePedallingFrequency) {
  const double ts = params_.fan_rc_sample_s;
  for (double cadence : {1.5, 2.0, 4.0, 7.0}) {
    flt::FanRepetitiveTime law{params_};
    Input in{};
    in.dt_s = 1e-3;
    in.assist_level = 3;
    in.cadence_rad_s = cadence;
    in.wheel_speed_mps = 2.0;
    for (int k = 0; k < 300; ++k) law.step(in);
    const double expected = std::clamp(2.0 * cadence * ts, kPi / 40.0, kPi / 5.0);
    EXPECT_NEAR(law.harmonic_rad_per_sample(), expected, 1e-12) << cadence;
  }
}

// GIVEN the float law closed-loop on a 3° hill ride with a pause and back-pedalling WHEN its inputs
// are replayed into the fixed law THEN every output sample agrees within the bound derived below
TEST_F(FanRepetitiveTimeTest, FloatAndFixedAgreeOnAClosedLoopRide) {
  // Tolerance, per RC sample (fixed formats in ebike/fixed/laws/fan.hpp): e is Q1_30, so its own
  // rounding is 0.5 LSB = 4.7e-10 m/s; the band-pass runs in Q8_23 (3 + 2 products, 0.5 LSB each,
  // amplified ≤ 1.5 by the section pole 1/3: 4.5e-7 m/s) × 0.0025 = 1.1e-9 m/s; the e-combination
  // (1 + |a + p_o| + a·p_o ≤ 4.4, plus 2 roundings) ≤ 7e-9 m/s × K_rr (≤ 2.26e3 N per m/s at
  // T_s = 0.05 s) = 1.6e-5 N; the internal model's three Q8_23 products 1.8e-7 N. The internal model
  // has its poles on the unit circle and, replayed open loop, never forgets: an error δ injected at
  // a sample rings at ω_h with amplitude δ/sin ω_h, and in the worst case (coherent errors) n samples
  // add to n·δ/(2 sin ω_h). The ride restarts the loop at 15 s and 25 s (pause, back-pedalling),
  // so n ≤ 300 samples (15 s at 0.05 s), ω_h ≈ 0.43 rad/sample on this hill: 300 × 1.6e-5 N / 0.84
  // = 5.7e-3 N, × r_F 0.35 = 2.0e-3 N·m; the DC assist path adds 2 × 1.5e-5 N. Bound 2.5e-3 N·m.
  const auto fp = fixed::host::to_fixed(params_);
  const auto rp = fixed::host::to_double(fp);
  flt::FanRepetitiveTime f{rp};
  fixed::FanRepetitiveTime x{fp};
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
  EXPECT_LT(worst, 2.5e-3);
  RecordProperty("worst_nm", std::to_string(worst));
}

// GIVEN NaN, ±inf and huge inputs WHEN either law steps THEN the output is finite and in [0, rated]
TEST_F(FanRepetitiveTimeTest, GarbageInputsGiveBoundedOutput) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  constexpr double inf = std::numeric_limits<double>::infinity();
  const double values[] = {nan, inf, -inf, 1e300, -1e300, 0.0, 3.0};
  flt::FanRepetitiveTime f{params_};
  fixed::FanRepetitiveTime x{fixed::host::to_fixed(params_)};
  for (double a : values)
    for (double b : values)
      for (double c : values)
        for (double dt : {nan, inf, -1.0, 1e-3, 0.5}) {
          Input in{};
          in.assist_level = 3;
          in.wheel_speed_mps = a;
          in.pedal_torque_nm = b;
          in.cadence_rad_s = c;
          in.crank_angle = a;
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

// GIVEN a seed of 12 N·m while pedalling at 3 m/s WHEN the law takes over THEN its first output is
// the seed's torque (hand-over blend, weight dt·5/s) and it moves at most by the blend rate towards
// its own DC assist, k_assist·F_h·r_F, in the first 0.1 s
TEST_F(FanRepetitiveTimeTest, ResetIsBumpless) {
  law::AssistSeed<flt::Numerics> seed{};
  seed.last_command.motor_torque_nm = 12.0;
  seed.last_input.dt_s = 1e-3;
  seed.last_input.assist_level = 3;
  seed.last_input.cadence_rad_s = 4.0;
  seed.last_input.pedal_torque_nm = 20.0;
  seed.last_input.wheel_speed_mps = 3.0;
  flt::FanRepetitiveTime f{params_};
  fixed::FanRepetitiveTime x{fixed::host::to_fixed(params_)};
  f.reset(seed);
  x.reset(fixed::host::to_fixed(seed));
  const double own_nm = 20.0 * params_.fan_rider_thrust_per_nm * 0.35;  // 11.67 N·m
  double prev = 12.0;
  for (int k = 0; k < 100; ++k) {
    const double a = f.step(seed.last_input).motor_torque_nm;
    const double b = x.step(fixed::host::to_fixed(seed.last_input)).motor_torque_nm.to_double();
    // Per tick the blend moves by ≤ dt·rate × |own − seed| plus the weight times own's change.
    ASSERT_LT(std::abs(a - prev), 5e-3 * std::abs(own_nm - 12.0) + 0.05) << k;
    ASSERT_NEAR(a, b, 1e-3) << k;
    prev = a;
  }
}

}  // namespace
}  // namespace ebike
